"""Calibrate the lift readout of an exported perception checkpoint (`MappingConfig.lift`).

The readout (`model/lift.py`) adds `gain_c * E_c + bias_c` to the map head's logits. Started
from a pretrained map head (which predicts no object) and `LIFT_GAIN`, it sits far from where
the evidence separates the classes: on dev_unseen the best threshold of E alone scores ~13x
the map mIoU of the uncalibrated logits, at E of 0.05-0.35 where the logits need ~0.9. SGD
through the whole model moves the readout's 174 numbers by lr per step, so at the joint
objective's ~25 s a step it would take hours. The readout is a per-class logistic regression
on a fixed offset (the map head's logits), so it is fitted directly: scan `trajectories`
training trajectories from their first frames with the frozen model (forward only), keep the
evidence, the offset and the window's map label of every observed cell at a few frames, and
fit each class's gain and bias by full-batch gradient descent on a weighted BCE, once per
positive weight; the held-out trajectories that follow (training data too) pick the weight
whose thresholded map scores best. Everything else stays as it is; the class-mixing term
keeps its value.

    python -m escape_jax.train.calibrate IN --data DATA --out OUT [--trajectories N] [--holdout N]
"""

from __future__ import annotations

import argparse
import functools
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import optax

from escape_jax import mapping
from escape_jax.config import SimConfig
from escape_jax.errors import UserError
from escape_jax.model.lift import class_evidence
from escape_jax.records import TrajectoryDataset, batched_renderer, window_labeller
from escape_jax.progress import Progress
from escape_jax.train.checkpoint import save_params

AT = (8, 16, 32)        # frames (counted from 1) at which the scanned memory is read


def readout_offset(params, evidence, logits, mcfg):
    """The map logits without the lift readout's affine part (its class mixing stays in)."""
    r = params["params"]["lift_readout"]
    return logits - class_evidence(evidence, mcfg) * r["gain"] - r["bias"]


def _evidence_scan():
    """Jitted (params, memory, rgb [T], poses [T]) -> (map logits, evidence) [T, G, G, 87]."""
    def run(params, memory, rgb, poses):
        def body(mem, xs):
            mem, out = mapping.mapping_step(params, mem, mapping.Observation(rgb=xs[0],
                                                                            pose=xs[1]))
            return mem, (out.map_logits, mem.evidence)
        return jax.lax.scan(body, memory, (rgb, poses))[1]
    return jax.jit(run)


def lift_statistics(params, mcfg, data, trajectories: int, frames: int = max(AT),
                    quiet: bool = False, first: int = 0):
    """(evidence, offset, label) f32/f32/bool[M, 87]: every cell seen (any evidence > 0) or
    labelled at frames `AT` of trajectories first .. first + trajectories - 1 of `data`, each
    scanned from its first frame with an empty memory, as in an episode."""
    if not mcfg.lift:
        raise UserError("calibration fits the lift readout: the checkpoint has lift=False")
    ds = TrajectoryDataset(data)
    sim = SimConfig.default(resolution=mcfg.image_size)
    render, labeller = batched_renderer(sim), window_labeller(sim, mcfg.grid_size, mcfg.cell)
    scan = _evidence_scan()
    rows = ([], [], [])
    ids = range(first, min(first + trajectories, len(ds)))
    if not ids:
        raise UserError(f"{data}: no trajectories from index {first} (it holds {len(ds)})")
    with Progress(len(ids), "lift statistics", quiet=quiet) as bar:
        for i in ids:
            rec = ds[i]
            w = ds.window_arrays([(rec, 0)], frames, mcfg.grid_size, render, labeller)
            mem = mapping.init_memory(params, mcfg, (0.0, 0.0))
            logits, ev = scan(params, mem, jnp.asarray(w["rgb"][0]), jnp.asarray(w["pose"][0]))
            for t in sorted({min(a, rec.length + 1) - 1 for a in AT}):
                e = np.asarray(class_evidence(ev[t], mcfg)).reshape(-1, mcfg.num_classes)
                off = np.asarray(readout_offset(params, ev[t], logits[t], mcfg))
                y = np.asarray(w["map_label"][0, t]).reshape(-1, mcfg.num_classes)
                keep = (e > 0).any(1) | y.any(1)
                for acc, a in zip(rows, (e, off.reshape(e.shape), y)):
                    acc.append(a[keep])
            bar.update(1)
    return tuple(np.concatenate(a) for a in rows)


def _weighted_bce(theta, e, off, y, pos_weight):
    z = off + e * theta[0] + theta[1]
    return jnp.mean(optax.sigmoid_binary_cross_entropy(z, y) * (1 + (pos_weight - 1) * y))


@functools.partial(jax.jit, static_argnames="iters")
def _descend(theta, e, off, y, pos_weight, lr, iters: int):
    """`iters` full-batch Adam steps on `_weighted_bce`. The rows and the weight are arguments,
    so one compilation serves every weight (as constants XLA would also try to fold them)."""
    tx = optax.adam(lr)

    def body(carry, _):
        th, st = carry
        up, st = tx.update(jax.grad(_weighted_bce)(th, e, off, y, pos_weight), st)
        return (optax.apply_updates(th, up), st), None

    return jax.lax.scan(body, (theta, tx.init(theta)), None, length=iters)[0][0]


_bce = jax.jit(_weighted_bce)


def fit_readout(evidence, offset, label, gain, bias, pos_weight: float, iters: int = 400,
                lr: float = 0.05):
    """Per-class (gain, bias) f32[87] minimising the mean weighted BCE of
    offset + gain * E + bias against the label, from the given start (Adam, full batch).
    Returns (gain, bias, loss before, loss after)."""
    data = tuple(jnp.asarray(a, jnp.float32) for a in (evidence, offset, label))
    theta = jnp.stack([jnp.asarray(gain), jnp.asarray(bias)])
    pw = jnp.float32(pos_weight)
    before = float(_bce(theta, *data, pw))
    theta = _descend(theta, *data, pw, jnp.float32(lr), iters)
    return np.asarray(theta[0]), np.asarray(theta[1]), before, float(_bce(theta, *data, pw))


def iou_bias(evidence, offset, label, gain, bias) -> np.ndarray:
    """f32[87]: for each class with positive rows, the bias whose decision offset + gain * E
    + bias > 0 has the highest IoU on the rows (exact: the rows' scores sorted, true and
    false positives counted down from the top); the given bias for the others. BCE, even
    weighted, aims at probabilities, the map's metric at the IoU of a thresholded map."""
    z = np.asarray(offset, np.float32) + np.asarray(evidence, np.float32) * np.asarray(gain)
    y = np.asarray(label, bool)
    out = np.array(bias, np.float32)
    for c in np.nonzero(y.any(0))[0]:
        order = np.argsort(-z[:, c], kind="stable")
        zs, ys = z[order, c], y[order, c]
        tp = np.cumsum(ys)
        fp = np.cumsum(~ys)
        last = np.r_[zs[1:] != zs[:-1], True]        # cut only between distinct scores
        iou = np.where(last, tp / (ys.sum() + fp), -1.0)
        k = int(np.argmax(iou))
        below = zs[k + 1] if k + 1 < len(zs) else zs[k] - 1.0
        out[c] = -0.5 * (zs[k] + below)             # the cut half-way to the next score
    return out


def readout_miou(evidence, offset, label, gain, bias) -> float:
    """Mean IoU of (offset + gain * E + bias > 0) on the rows over the classes labelled or
    predicted (union > 0), as `escape eval perception` scores a map: a class predicted where
    it never occurs counts as an IoU of 0. (Until 2026-12-24 over the labelled classes only,
    which could not see a readout's false classes.)"""
    pred = offset + evidence * gain + bias > 0
    inter, union = (pred & label).sum(0), (pred | label).sum(0)
    ok = union > 0
    return float(np.mean(inter[ok] / union[ok])) if ok.any() else 0.0


def calibrate(src, data, out, trajectories: int = 40, pos_weights=(1.0, 3.0, 10.0),
              holdout: int = 20, quiet: bool = False, name: str | None = None,
              iou_cut: bool = False) -> dict:
    """Fit the readout of the exported folder `src` on the first `trajectories` trajectories
    of `data`, once per BCE positive weight (with `iou_cut`, each fit also with every class's
    bias moved to the cut of best IoU on the fitted rows), keep the fit with the best map
    mIoU on the next `holdout` trajectories (training data, never an evaluation split), or
    the readout it started from where none beats it (a readout fitted for other evidence,
    e.g. before `lift_winner`, can), and export the result to `out` (its meta records the
    calibration, and `name`, the label run summaries give the checkpoint). Returns the
    fit's figures."""
    from escape_jax.eval.run_perception import load_perception, perception_config

    if not perception_config(src)[1].lift:        # from the meta alone, before any parameter
        raise UserError(f"{src}: calibration fits the lift readout, and this checkpoint has "
                        "lift=False")
    params, mcfg, meta = load_perception(src)
    rows = tuple(jnp.asarray(a, jnp.float32)
                 for a in lift_statistics(params, mcfg, data, trajectories, quiet=quiet))
    held = lift_statistics(params, mcfg, data, holdout, quiet=quiet, first=trajectories)
    r = params["params"]["lift_readout"]
    fits = []
    for pw in pos_weights:
        gain, bias, before, after = fit_readout(*rows, r["gain"], r["bias"], float(pw))
        for cut in ("bce", "iou") if iou_cut else ("bce",):
            if cut == "iou":
                bias = iou_bias(*rows, gain, bias)
            fits.append({"pos_weight": float(pw), "bias": cut, "loss_before": before,
                         "loss_after": after, "holdout_miou": readout_miou(*held, gain, bias),
                         "fit": (gain, bias)})
    start = {"pos_weight": None, "bias": "start", "loss_before": None, "loss_after": None,
             "holdout_miou": readout_miou(*held, r["gain"], r["bias"]),
             "fit": (np.asarray(r["gain"]), np.asarray(r["bias"]))}
    best = max([start, *fits], key=lambda f: f["holdout_miou"])   # never worse than the start
    gain, bias = best["fit"]
    new = jax.tree_util.tree_map(lambda x: x, params)
    new["params"]["lift_readout"] = {**r, "gain": jnp.asarray(gain), "bias": jnp.asarray(bias)}
    info = {"from": str(src), "data": str(data), "trajectories": trajectories,
            "holdout": holdout, "rows": int(rows[2].shape[0]),
            "holdout_miou_before": start["holdout_miou"],
            "fits": [{k: v for k, v in f.items() if k != "fit"} for f in fits],
            **{k: v for k, v in best.items() if k != "fit"}}
    meta = {**meta, "calibration": info, **({"name": name} if name else {})}
    save_params(out, new, meta, int(meta.get("step", 0)))
    return info


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m escape_jax.train.calibrate",
                                 description=__doc__.split("\n\n")[0])
    ap.add_argument("src", help="exported perception folder with lift=true")
    ap.add_argument("--data", required=True, help="training dataset (escape alfred collect)")
    ap.add_argument("--out", required=True, help="folder for the calibrated export")
    ap.add_argument("--trajectories", type=int, default=40)
    ap.add_argument("--iou-bias", action="store_true",
                    help="also try each fit with every class's bias at its best IoU")
    ap.add_argument("--pos-weights", default="1,3,10",
                    help="BCE positive weights to fit, comma-separated")
    ap.add_argument("--name", default=None, help="the checkpoint's label in run summaries")
    ap.add_argument("--holdout", type=int, default=20,
                    help="trajectories after those fitted on that choose the BCE weight")
    a = ap.parse_args(argv)
    if Path(a.out).resolve() == Path(a.src).resolve():
        raise SystemExit("--out must differ from the source folder (it is replaced whole)")
    try:
        weights = tuple(float(w) for w in a.pos_weights.split(","))
    except ValueError:
        raise SystemExit(f"--pos-weights: comma-separated numbers, got {a.pos_weights!r}")
    info = calibrate(a.src, a.data, a.out, a.trajectories, weights, a.holdout, name=a.name,
                     iou_cut=a.iou_bias)
    for f in info["fits"]:
        print(f"pos_weight {f['pos_weight']:g}, {f['bias']} bias: weighted BCE "
              f"{f['loss_before']:.4f} -> {f['loss_after']:.4f}, held-out map mIoU "
              f"{f['holdout_miou']:.4f}")
    pick = ("the readout it started from" if info["bias"] == "start"
            else f"pos_weight {info['pos_weight']:g}, {info['bias']} bias")
    print(f"calibrated {a.src} -> {a.out} ({pick}; held-out map "
          f"mIoU {info['holdout_miou_before']:.4f} -> {info['holdout_miou']:.4f}, "
          f"{info['rows']} cells fitted)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
