"""The data-parallel run both parallel tests compare against, trained once per session."""

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

SCRIPT = textwrap.dedent("""
    import json, sys
    import jax, numpy as np
    from escape_jax.train.config import PerceptionTrainConfig
    from escape_jax.train.perception import train
    root, data = sys.argv[1], sys.argv[2]
    assert jax.device_count() == 2, jax.devices()
    cfg = PerceptionTrainConfig.tiny(steps=2, checkpoint_every=2)
    one = train(cfg, data, root + "/one", num_devices=1, quiet=True)
    two = train(cfg, data, root + "/two", num_devices=2, quiet=True)
    diff = max(float(np.max(np.abs(np.asarray(a) - np.asarray(b))))
               for a, b in zip(jax.tree.leaves(one.params), jax.tree.leaves(two.params)))
    rows = [json.loads(open(root + f"/{k}/metrics.jsonl").read().splitlines()[-1]) for k in ("one", "two")]
    leaves = [np.asarray(x, np.float64) for x in jax.tree.leaves(one.params)]
    print(json.dumps({"param_diff": diff, "loss_one": rows[0]["loss"], "loss_two": rows[1]["loss"],
                      "abs_sum_one": float(sum(np.abs(l).sum() for l in leaves)),
                      "first_one": float(leaves[0].ravel()[0])}))
""")


@pytest.fixture(scope="session")
def one_and_two_devices(tmp_path_factory, toy_data):
    """The tiny preset trained 2 steps on one and on two forced host devices, in one process:
    {"param_diff", "loss_one", "loss_two", "abs_sum_one", "first_one"}."""
    root = tmp_path_factory.mktemp("sharding")
    env = dict(os.environ, XLA_FLAGS="--xla_force_host_platform_device_count=2",
               PYTHONPATH=str(Path(__file__).resolve().parents[2]))
    out = subprocess.run([sys.executable, "-c", SCRIPT, str(root), str(toy_data)], env=env,
                         capture_output=True, text=True, timeout=900)
    assert out.returncode == 0, out.stderr[-3000:]
    return json.loads(out.stdout.strip().splitlines()[-1])
