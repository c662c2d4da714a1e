"""Data parallelism equals one device: over 2 forced host devices in one process, and over 2
processes (one CPU device each, `jax.distributed` with gloo collectives)."""

import json
import os
import socket
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

ROOT = str(Path(__file__).resolve().parents[2])

DEVICES = textwrap.dedent("""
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

PROCESSES = textwrap.dedent("""
    import json, sys
    import jax
    pid, n, port, root, data = int(sys.argv[1]), int(sys.argv[2]), *sys.argv[3:6]
    jax.config.update("jax_cpu_collectives_implementation", "gloo")
    jax.distributed.initialize(coordinator_address="127.0.0.1:" + port, num_processes=n,
                               process_id=pid)
    import numpy as np
    from escape_jax.train.config import PerceptionTrainConfig
    from escape_jax.train.perception import train
    assert jax.process_count() == n and jax.device_count() == n, jax.devices()
    st = train(PerceptionTrainConfig.tiny(steps=2, checkpoint_every=2), data, f"{root}/run",
               quiet=True)
    leaves = [np.asarray(x.addressable_data(0), np.float64) for x in jax.tree.leaves(st.params)]
    rows = open(f"{root}/run/metrics.jsonl").read().splitlines() if pid == 0 else []
    print(json.dumps({"abs_sum": float(sum(np.abs(l).sum() for l in leaves)),
                      "first": float(leaves[0].ravel()[0]), "log_rows": len(rows),
                      "loss": json.loads(rows[-1])["loss"] if rows else None}))
""")


@pytest.fixture(scope="module")
def one_and_two_devices(tmp_path_factory, toy_data):
    """The tiny preset trained 2 steps on one and on two forced host devices, in one process."""
    root = tmp_path_factory.mktemp("sharding")
    env = dict(os.environ, XLA_FLAGS="--xla_force_host_platform_device_count=2", PYTHONPATH=ROOT)
    out = subprocess.run([sys.executable, "-c", DEVICES, str(root), str(toy_data)], env=env,
                         capture_output=True, text=True, timeout=900)
    assert out.returncode == 0, out.stderr[-3000:]
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_two_devices_match_one(one_and_two_devices):
    res = one_and_two_devices
    assert abs(res["loss_one"] - res["loss_two"]) <= 1e-5 * max(1.0, abs(res["loss_one"]))
    assert res["param_diff"] < 1e-5


def test_two_processes_match_one_device(tmp_path, one_and_two_devices, toy_data):
    one, n = one_and_two_devices, 2
    env = dict(os.environ, PYTHONPATH=ROOT)
    env.pop("XLA_FLAGS", None)
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = str(s.getsockname()[1])
    procs = [subprocess.Popen([sys.executable, "-c", PROCESSES, str(i), str(n), port,
                               str(tmp_path), str(toy_data)],
                              env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
             for i in range(n)]
    outs = [p.communicate(timeout=900) for p in procs]
    for p, (_, err) in zip(procs, outs):
        assert p.returncode == 0, err[-3000:]
    lead, other = [json.loads(o.strip().splitlines()[-1]) for o, _ in outs]
    assert lead["log_rows"] == 2 and other["log_rows"] == 0      # one writer for the log
    assert abs(lead["loss"] - one["loss_one"]) <= 1e-5 * max(1.0, abs(one["loss_one"]))
    for r in (lead, other):                                       # replicated, equal params
        assert abs(r["abs_sum"] - one["abs_sum_one"]) <= 1e-5 * one["abs_sum_one"]
        assert abs(r["first"] - one["first_one"]) <= 1e-5
