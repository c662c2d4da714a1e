import pytest

from escape_jax.eval.metrics import EpisodeResult, aggregate, aggregate_by_type


def test_hand_computed_example():
    eps = [
        EpisodeResult("pick_and_place_simple", True, 1, 1, steps=40, expert_length=20),
        EpisodeResult("pick_heat_then_place_in_recep", False, 2, 3, steps=10, expert_length=30),
        EpisodeResult("pick_heat_then_place_in_recep", True, 4, 4, steps=25, expert_length=50),
    ]
    m = aggregate(eps)
    assert m["n"] == 3
    assert m["sr"] == pytest.approx(2 / 3)
    assert m["gc"] == pytest.approx(7 / 8)                   # micro-average, not mean of ratios
    # s_spl: 1*min(1,20/40)=0.5 ; 0 ; 1*min(1,50/25)=1
    assert m["plwsr"] == pytest.approx((0.5 * 20 + 0 + 1.0 * 50) / 100)
    # pc_spl: 1*0.5 ; (2/3)*1 ; 1*1
    assert m["plwgc"] == pytest.approx((0.5 * 20 + (2 / 3) * 30 + 50) / 100)
    by = aggregate_by_type(eps)
    assert by["pick_heat_then_place_in_recep"]["sr"] == pytest.approx(0.5)
    assert by["all"] == m


def test_stop_at_first_step_is_not_logged():
    eps = [EpisodeResult("pick_and_place_simple", False, 0, 1, steps=0, expert_length=20),
           EpisodeResult("pick_and_place_simple", True, 1, 1, steps=20, expert_length=20)]
    assert aggregate(eps)["n"] == 1 and aggregate(eps)["sr"] == 1.0


def test_inconsistent_results_are_rejected():
    with pytest.raises(ValueError):
        EpisodeResult("x", True, 1, 2, steps=3, expert_length=3)
    with pytest.raises(ValueError):
        EpisodeResult("x", False, 3, 2, steps=3, expert_length=3)
