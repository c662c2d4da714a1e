"""Data-parallel training over 2 (forced host) devices gives the loss and parameters of 1."""


def test_two_devices_match_one(one_and_two_devices):
    res = one_and_two_devices
    assert abs(res["loss_one"] - res["loss_two"]) <= 1e-5 * max(1.0, abs(res["loss_one"]))
    assert res["param_diff"] < 1e-5
