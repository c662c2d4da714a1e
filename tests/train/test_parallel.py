"""Data parallelism equals one device: over 2 processes (one CPU device each, `jax.distributed`
with gloo collectives), the path `escape train perception` takes on several hosts. The same
sharded step over 2 forced host devices in one process was tested here too until 2026-12-24;
it compiled the same program a third time (~45 s of the suite's 15 minutes) for no path of
its own. Both sides train the tiny preset without OME and MRU: what is tested is
the sharding of the batch and the gradient's all-reduce, which no layer changes, and the
smaller program compiles in half the time."""

import json
import os
import socket
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

ROOT = str(Path(__file__).resolve().parents[2])

ONE = textwrap.dedent("""
    import json, sys
    import jax, numpy as np
    from escape_jax.model.config import MappingConfig
    from escape_jax.train.config import PerceptionTrainConfig
    from escape_jax.train.perception import train
    root, data = sys.argv[1], sys.argv[2]
    st = train(PerceptionTrainConfig.tiny(steps=2, checkpoint_every=2), data, root + "/one",
               num_devices=1, quiet=True, mcfg=MappingConfig.tiny(use_ome=False, use_mru=False))
    np.savez(f"{root}/one.npz", *[np.asarray(x) for x in jax.tree.leaves(st.params)])
    row = json.loads(open(root + "/one/metrics.jsonl").read().splitlines()[-1])
    print(json.dumps({"loss_one": row["loss"]}))
""")

PROCESSES = textwrap.dedent("""
    import json, sys
    import jax
    pid, n, port, root, data = int(sys.argv[1]), int(sys.argv[2]), *sys.argv[3:6]
    jax.config.update("jax_cpu_collectives_implementation", "gloo")
    jax.distributed.initialize(coordinator_address="127.0.0.1:" + port, num_processes=n,
                               process_id=pid)
    import numpy as np
    from escape_jax.model.config import MappingConfig
    from escape_jax.train.config import PerceptionTrainConfig
    from escape_jax.train.perception import train
    assert jax.process_count() == n and jax.device_count() == n, jax.devices()
    st = train(PerceptionTrainConfig.tiny(steps=2, checkpoint_every=2), data, f"{root}/run",
               quiet=True, mcfg=MappingConfig.tiny(use_ome=False, use_mru=False))
    np.savez(f"{root}/process_{pid}.npz",
             *[np.asarray(x.addressable_data(0)) for x in jax.tree.leaves(st.params)])
    rows = open(f"{root}/run/metrics.jsonl").read().splitlines() if pid == 0 else []
    print(json.dumps({"log_rows": len(rows),
                      "loss": json.loads(rows[-1])["loss"] if rows else None}))
""")


@pytest.fixture(scope="module")
def one_device(tmp_path_factory, toy_data):
    """The tiny preset trained 2 steps on one device, in a process of its own. Both sides train the tiny preset without OME and MRU: what is tested is
the sharding of the batch and the gradient's all-reduce, which no layer changes, and the
smaller program compiles in half the time."""
    root = tmp_path_factory.mktemp("sharding")
    env = dict(os.environ, PYTHONPATH=ROOT)
    env.pop("XLA_FLAGS", None)
    out = subprocess.run([sys.executable, "-c", ONE, str(root), str(toy_data)], env=env,
                         capture_output=True, text=True, timeout=900)
    assert out.returncode == 0, out.stderr[-3000:]
    return json.loads(out.stdout.strip().splitlines()[-1]), root


def _leaves(path):
    with np.load(path) as z:
        return [z[f"arr_{i}"] for i in range(len(z.files))]


def _assert_same_params(got, want):
    """Every leaf of the params, element by element, within 1e-5."""
    assert len(got) == len(want) > 0
    for i, (g, w) in enumerate(zip(got, want)):
        assert g.shape == w.shape, i
        np.testing.assert_allclose(g, w, rtol=0, atol=1e-5, err_msg=f"leaf {i}")


def test_two_processes_match_one_device(tmp_path, one_device, toy_data):
    (one, root), n = one_device, 2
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
    for pid in range(n):                                          # replicated, equal params
        _assert_same_params(_leaves(tmp_path / f"process_{pid}.npz"), _leaves(root / "one.npz"))
