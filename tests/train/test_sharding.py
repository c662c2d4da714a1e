"""Data-parallel training over 2 (forced host) devices gives the loss and parameters of 1."""

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

SCRIPT = textwrap.dedent("""
    import json, sys
    import jax, numpy as np
    from escape_jax.train.config import PerceptionTrainConfig
    from escape_jax.train.perception import train
    from tests.train.toydata import write_toy_dataset
    root = sys.argv[1]
    assert jax.device_count() == 2, jax.devices()
    data = write_toy_dataset(root + "/data")
    cfg = PerceptionTrainConfig.tiny(steps=2, checkpoint_every=2)
    one = train(cfg, data, root + "/one", num_devices=1, quiet=True)
    two = train(cfg, data, root + "/two", num_devices=2, quiet=True)
    diff = max(float(np.max(np.abs(np.asarray(a) - np.asarray(b))))
               for a, b in zip(jax.tree.leaves(one.params), jax.tree.leaves(two.params)))
    rows = [json.loads(open(root + f"/{k}/metrics.jsonl").read().splitlines()[-1]) for k in ("one", "two")]
    print(json.dumps({"param_diff": diff, "loss_one": rows[0]["loss"], "loss_two": rows[1]["loss"]}))
""")


def test_two_devices_match_one(tmp_path):
    env = dict(os.environ, XLA_FLAGS="--xla_force_host_platform_device_count=2",
               PYTHONPATH=str(Path(__file__).resolve().parents[2]))
    out = subprocess.run([sys.executable, "-c", SCRIPT, str(tmp_path)], env=env,
                         capture_output=True, text=True, timeout=900)
    assert out.returncode == 0, out.stderr[-3000:]
    res = json.loads(out.stdout.strip().splitlines()[-1])
    assert abs(res["loss_one"] - res["loss_two"]) <= 1e-5 * max(1.0, abs(res["loss_one"]))
    assert res["param_diff"] < 1e-5
