"""Two processes (one CPU device each, `jax.distributed` with gloo collectives) train like one
process on one device."""

import json
import os
import socket
import subprocess
import sys
import textwrap
from pathlib import Path

SCRIPT = textwrap.dedent("""
    import json, sys
    import jax
    pid, n, port, root, data = int(sys.argv[1]), int(sys.argv[2]), *sys.argv[3:6]
    if n > 1:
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


def _run(n, root, data):
    env = dict(os.environ, PYTHONPATH=str(Path(__file__).resolve().parents[2]))
    env.pop("XLA_FLAGS", None)
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = str(s.getsockname()[1])
    procs = [subprocess.Popen([sys.executable, "-c", SCRIPT, str(i), str(n), port, str(root), str(data)],
                              env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
             for i in range(n)]
    outs = [p.communicate(timeout=900) for p in procs]
    for p, (_, err) in zip(procs, outs):
        assert p.returncode == 0, err[-3000:]
    return [json.loads(o.strip().splitlines()[-1]) for o, _ in outs]


def test_two_processes_match_one(tmp_path, one_and_two_devices, toy_data):
    """Against the one-device run of the sharding fixture (the same tiny run, one process)."""
    one = one_and_two_devices
    lead, other = _run(2, tmp_path / "two", toy_data)
    assert lead["log_rows"] == 2 and other["log_rows"] == 0      # one writer for the log
    assert abs(lead["loss"] - one["loss_one"]) <= 1e-5 * max(1.0, abs(one["loss_one"]))
    for r in (lead, other):                                       # replicated, equal params
        assert abs(r["abs_sum"] - one["abs_sum_one"]) <= 1e-5 * one["abs_sum_one"]
        assert abs(r["first"] - one["first_one"]) <= 1e-5
