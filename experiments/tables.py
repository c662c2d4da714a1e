"""The agent's tables, generated from `escape evaluate` run summaries (no number typed by hand).

    python experiments/tables.py runs/evaluate/*/summary.json --keep docs/runs --out docs/results.md

Each summary.json (written by `escape evaluate` and `escape evaluate --expert`) gives one row:
SR / GC / PLWSR / PLWGC / EF per split and instruction mode, the failure analysis, and a bar
chart of SR per row (PNG, OpenCV) beside the Markdown. Rows that differ only in the
exploration seed (`--seed`, on the same episodes) also make one line of the seeds table
(the paper's Table 2 form: mean +- standard deviation over the seeds). `--keep DIR` copies
the summaries used into DIR (committed), so `python experiments/tables.py docs/runs/*.json
--out ...` regenerates the same file later.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import shutil
from pathlib import Path

import cv2
import numpy as np

from escape_jax.agent.policy import REVISION, PolicyConfig
from escape_jax.eval.evaluate import run_name
from escape_jax.train.checkpoint import SHIPPED, read_meta

ORDER = ("expert", "oracle", "oracle w/o AEP", "gt-masks", "film", "escape", "escape w/ SQ",
         "escape w/o AEP")
FAILURES = ("language error", "object not found", "navigation collision",
            "interaction failure", "other")


def row_name(cfg: dict) -> str:
    """The agent's name: its source, with the paper's ablation names (w/ SQ: `--masks static`;
    w/o AEP: `--no-aep`)."""
    name = cfg["perception"] + (" w/ SQ" if cfg.get("masks") == "static" else "")
    return name + ("" if cfg.get("aep", True) else " w/o AEP")


BEGIN, END = "<!-- agent-tables: begin -->", "<!-- agent-tables: end -->"


def put_in_readme(path: Path, block: list[str]) -> None:
    """Replace the lines between BEGIN and END of `path` with `block` (both must be there)."""
    text = path.read_text()
    if BEGIN not in text or END not in text:
        raise SystemExit(f"{path}: no {BEGIN} ... {END} block to fill")
    head, rest = text.split(BEGIN, 1)
    tail = rest.split(END, 1)[1]
    path.write_text(head + BEGIN + "\n" + "\n".join(block) + "\n" + END + tail)


# what summaries that name no monitor ran: the shipped folder, whose monitor (trained on the
# stage-9 maps) has been the only one shipped so far; a newly shipped one gets a name
LEGACY_MONITOR = "monitor_cpu"
SHIPPED_MONITOR = read_meta(SHIPPED / "monitor_cpu").get("name", "monitor_cpu")


SHIPPED_CHECKPOINTS = {source: read_meta(SHIPPED / folder).get("name", folder)
                       for source, folder in (("escape", "perception_cpu"),
                                              ("gt-masks", "perception_cpu"),
                                              ("film", "film_cpu"))}


def monitor_of(summary: dict) -> str:
    """The monitor a row's agent read: the summary's record, else its --monitor-dir, else the
    one shipped before summaries recorded it."""
    if summary.get("monitor"):
        return summary["monitor"]
    folder = summary["config"].get("monitor_dir")
    return run_name(Path(folder)) if folder else LEGACY_MONITOR


def load(paths) -> list[dict]:
    rows = []
    for p in paths:
        s = json.loads(Path(p).read_text())
        c = s["config"]
        base = row_name(c)
        tag = f" ({s['checkpoint']})" if s.get("checkpoint") else ""   # what it read
        monitor = monitor_of(s)
        if c["perception"] not in ("oracle", "expert") and monitor != SHIPPED_MONITOR:
            tag += f" [monitor {monitor}]"
        if c["perception"] != "expert" and s.get("policy") != REVISION:  # an older policy
            tag += (f" [policy of {s['policy']}]" if "policy" in s
                    else f" [policy before {REVISION}]")
        sets = dict(c.get("policy") or {})                 # --policy-set overrides
        if s.get("policy") == REVISION:                    # today's defaults change nothing
            default = {f.name: f.default for f in dataclasses.fields(PolicyConfig)}
            sets = {k: v for k, v in sets.items() if default.get(k, object()) != v}
        if sets:
            tag += " [" + ", ".join(f"{k}={v}" for k, v in sorted(sets.items())) + "]"
        if c.get("masks", "grounding") not in ("grounding", "static"):   # --masks (but SQ)
            tag += f" [masks {c['masks']}]"
        if c.get("mask_cells"):                             # --mask-cells
            tag += " [mask cells]"
        if c.get("target_evidence"):                        # --target-evidence
            tag += " [target evidence]"
        if c.get("nav_max"):                                # --nav-max
            tag += " [nav max]"
        seed = int(c.get("seed", 0))
        shipped = c["perception"] in ("expert", "oracle") or (
            s.get("checkpoint") == SHIPPED_CHECKPOINTS.get(c["perception"])
            and monitor == SHIPPED_MONITOR)
        current = shipped and (c["perception"] == "expert" or (
            s.get("policy") == REVISION and not sets
            and c.get("masks", "grounding") == "grounding" and not c.get("mask_cells")
            and not c.get("target_evidence") and not c.get("nav_max")))
        rows.append({"path": str(p), "split": c["split"], "instructions": c["instructions"],
                     "language": c["language"], "base": base, "label": base + tag,
                     "name": base + tag + (f" [seed {seed}]" if seed else ""), "seed": seed,
                     "current": current, "summary": s})
    rank = {n: i for i, n in enumerate(ORDER)}
    rows.sort(key=lambda r: (r["split"], r["instructions"], rank.get(r["base"], 99), r["name"]))
    return rows


def headline(rows) -> list[dict]:
    """The README's rows: the shipped agent as it is today (the expert; every other source with
    today's policy, the shipped checkpoint and monitor, no override, seed 0), one per split,
    instruction mode, agent and language: the one on the most episodes."""
    best: dict = {}
    for r in rows:
        if not r["current"] or r["seed"]:
            continue
        key = (r["split"], r["instructions"], r["base"], r["language"])
        n = r["summary"]["metrics"]["all"]["n"]
        if key not in best or n > best[key]["summary"]["metrics"]["all"]["n"]:
            best[key] = r
    return [r for r in rows if r in best.values()]


def headline_perception(rows) -> list[dict]:
    """The maps-and-masks rows of the shipped checkpoints (their files are named after them)."""
    names = {n.replace(" ", "_") for n in SHIPPED_CHECKPOINTS.values()}
    return [r for r in rows if r["checkpoint"] in names]


def metrics_table(rows) -> list[str]:
    out = ["| split | instructions | agent | language | episodes | SR | GC | PLWSR | PLWGC "
           "| EF (PLWSR/SR) | PLWGC/GC |", "|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        m = r["summary"]["metrics"]["all"]
        out.append(f"| {r['split']} | {r['instructions']} | {r['name']} | {r['language']} | "
                   f"{m['n']} | {m['sr']:.3f} | {m['gc']:.3f} | {m['plwsr']:.3f} | "
                   f"{m['plwgc']:.3f} | {m['ef']:.2f} | {m['ef_gc']:.2f} |")
    return out


SEEDED = ("sr", "gc", "plwsr", "plwgc")


def seeds_table(rows) -> list[str]:
    """One line per agent run on two or more exploration seeds (same split, instructions,
    language, checkpoint and episode count): mean +- sample standard deviation."""
    groups: dict = {}
    for r in rows:
        key = (r["split"], r["instructions"], r["label"], r["language"],
               r["summary"]["metrics"]["all"]["n"])
        groups.setdefault(key, {})[r["seed"]] = r["summary"]["metrics"]["all"]
    out = ["| split | instructions | agent | language | episodes | seeds | "
           + " | ".join(k.upper() for k in SEEDED) + " |",
           "|---|---|---|---|---|---|" + "---|" * len(SEEDED)]
    for (split, instr, label, lang, n), by_seed in groups.items():
        if len(by_seed) < 2:
            continue
        cells = []
        for k in SEEDED:
            v = np.array([m[k] for m in by_seed.values()])
            cells.append(f"{v.mean():.3f} ± {v.std(ddof=1):.3f}")
        seeds = ",".join(str(x) for x in sorted(by_seed))
        out.append(f"| {split} | {instr} | {label} | {lang} | {n} | {seeds} | "
                   + " | ".join(cells) + " |")
    return out if len(out) > 2 else []


PERCEPTION = (("map_miou", "map mIoU"), ("image_miou", "image mIoU"), ("floor_iou", "Floor IoU"),
              ("map_miou_large", "furniture mIoU"), ("map_miou_small", "small-object mIoU"),
              ("map_recall_small", "small-object recall"),
              ("depth_absrel", "depth AbsRel"), ("depth_delta1", "depth delta<1.25"))


def load_perception(paths) -> list[dict]:
    """One row per file of `escape eval perception --json` lines: its split (a --data folder
    by its name), source (`perception`, escape unless said), control and metrics; the
    checkpoint is the file's name up to its first '.'."""
    rows = []
    for p in paths:
        lines = [json.loads(x) for x in Path(p).read_text().splitlines() if x.strip()]
        if not lines:
            raise SystemExit(f"{p}: no eval perception lines")
        first = lines[0]
        rows.append({"checkpoint": Path(p).name.split(".")[0],
                     "split": Path(first["split"]).name,
                     "source": first.get("perception", "escape"),
                     "control": first.get("control", "none"), "n": first.get("n", "-"),
                     "values": {x["name"]: x["value"] for x in lines}})
    rows.sort(key=lambda r: (r["split"], r["source"], r["checkpoint"], r["control"] != "none"))
    return rows


def perception_table(rows) -> list[str]:
    out = ["| split | mapper | checkpoint | frames seen | trajectories | "
           + " | ".join(label for _, label in PERCEPTION) + " |",
           "|---|---|---|---|---|" + "---|" * len(PERCEPTION)]
    for r in rows:
        v = r["values"]
        seen = "black frames" if r["control"] == "black" else (
            "real, grid shifted" if r["control"] == "shift" else "real")
        out.append(f"| {r['split']} | {r['source']} | {r['checkpoint']} | {seen} | {r['n']} | "
                   + " | ".join(f"{v[k]:.{4 if k == 'map_miou' else 3}f}" if k in v else "-"
                                for k, _ in PERCEPTION)
                   + " |")
    return out


def failure_table(rows) -> list[str]:
    """The paper's categories, and the part of "object not found" whose target the true
    image showed (seen, not found in the map; '-' for runs older than that record)."""
    out = ["| split | instructions | agent | SR | " + " | ".join(FAILURES)
           + " | not found, was in view |", "|---|---|---|---|" + "---|" * (len(FAILURES) + 1)]
    for r in rows:
        if r["name"] == "expert":
            continue
        s = r["summary"]
        f = s["failures"]
        seen = s.get("not_found_in_view")
        out.append(f"| {r['split']} | {r['instructions']} | {r['name']} | "
                   f"{s['metrics']['all']['sr']:.3f} | "
                   + " | ".join(f"{f.get(k, 0.0):.3f}" for k in FAILURES)
                   + f" | {'-' if seen is None else f'{seen:.3f}'} |")
    return out


def by_type_table(rows, split: str, instructions: str) -> list[str]:
    chosen = [r for r in rows if r["split"] == split and r["instructions"] == instructions]
    types = sorted({t for r in chosen for t in r["summary"]["metrics"] if t != "all"})
    out = ["| task type | " + " | ".join(f"{r['name']} ({r['summary']['episodes']})"
                                         for r in chosen) + " |",
           "|---|" + "---|" * len(chosen)]
    for t in types:
        cells = []
        for r in chosen:
            m = r["summary"]["metrics"].get(t)
            cells.append(f"{m['sr']:.2f} ({m['n']})" if m else "-")
        out.append(f"| {t} | " + " | ".join(cells) + " |")
    return out


def bar_chart(rows, path: Path) -> None:
    """SR per row as horizontal bars (OpenCV), one colour per split."""
    h, left, width = 26, 330, 420
    img = np.full((h * len(rows) + 40, left + width + 70, 3), 255, np.uint8)
    colours = {}
    palette = [(70, 130, 180), (220, 120, 60), (90, 170, 90), (150, 90, 170)]
    for i, r in enumerate(rows):
        c = colours.setdefault(r["split"], palette[len(colours) % len(palette)])
        sr = r["summary"]["metrics"]["all"]["sr"]
        y = 20 + i * h
        label = f"{r['split']} {r['instructions']} {r['name']}"
        cv2.putText(img, label, (8, y + 16), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (0, 0, 0), 1,
                    cv2.LINE_AA)
        cv2.rectangle(img, (left, y + 3), (left + int(width * sr), y + h - 5), c[::-1], -1)
        cv2.putText(img, f"{sr:.3f}", (left + int(width * sr) + 6, y + 16),
                    cv2.FONT_HERSHEY_SIMPLEX, 0.45, (0, 0, 0), 1, cv2.LINE_AA)
    cv2.putText(img, "success rate", (left, 14), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (0, 0, 0), 1,
                cv2.LINE_AA)
    cv2.imwrite(str(path), img)


def keep_copies(paths, keep: Path) -> list[Path]:
    """`paths` copied into `keep` (a summary.json under its run folder's name)."""
    keep.mkdir(parents=True, exist_ok=True)
    kept = []
    for p in paths:
        dst = keep / (p.parent.name + ".json" if p.name == "summary.json" else p.name)
        if p.resolve() != dst.resolve():
            shutil.copy(p, dst)
        kept.append(dst)
    return kept


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("summaries", nargs="+")
    ap.add_argument("--out", default="docs/results.md")
    ap.add_argument("--keep", default=None, help="copy the summaries used into this folder")
    ap.add_argument("--note", default="", help="when and where the runs were made")
    ap.add_argument("--perception", nargs="*", default=[], metavar="JSONL",
                    help="files of `escape eval perception --json` lines (one row each; "
                         "copied into --keep too): the map and mask table")
    ap.add_argument("--readme", default=None,
                    help="also put the metric and failure tables between the README's "
                         f"{BEGIN} and {END} lines")
    a = ap.parse_args()
    paths = [Path(p) for p in a.summaries]
    ppaths = [Path(p) for p in a.perception]
    if a.keep:
        paths, ppaths = keep_copies(paths, Path(a.keep)), keep_copies(ppaths, Path(a.keep))
    rows = load(paths)
    out = Path(a.out)
    chart = out.with_name(out.stem + "_sr.png")
    bar_chart(rows, chart)
    lines = ["# Agent results", "",
             "Generated by `python experiments/tables.py " + " ".join(str(p) for p in paths)
             + ("" if not ppaths else " --perception " + " ".join(str(p) for p in ppaths))
             + f" --out {out}` from the run summaries of `escape evaluate`; the commands are "
             "in `experiments/agent.sh`. `oracle` and `gt-masks` read the simulator's truth "
             "(docs/agent.md); `expert` is the full-knowledge planner."
             + (f" {a.note}" if a.note else ""), "",
             "## SR, GC, PLWSR, PLWGC and EF", ""] + metrics_table(rows) + [
             "", f"![success rates]({chart.name})", ""]
    seeded = seeds_table(rows)
    if seeded:
        lines += ["## Over exploration seeds (Table 2's form: mean ± std)", ""] + seeded + [""]
    lines += ["## Failure analysis (fraction of episodes)", ""] + failure_table(rows)
    for split, instr in sorted({(r["split"], r["instructions"]) for r in rows}):
        lines += ["", f"## SR per task type: {split}, {instr} (episodes)", ""]
        lines += by_type_table(rows, split, instr)
    prows = load_perception(ppaths)
    if prows:
        lines += ["", "## Maps and masks (`escape eval perception`, Table 3's measures)", "",
                  "Each row: `escape eval perception --json` on the split's first trajectories "
                  "(32 frames each) from the files " + " ".join(str(p) for p in ppaths)
                  + "; the black-frame rows are the same model without seeing.", ""]
        lines += perception_table(prows)
    out.write_text("\n".join(lines) + "\n")
    if a.readme:
        top = headline(rows)
        block = [f"The shipped agent today ({len(top)} of the {len(rows)} rows of {out}: today's "
                 "policy, the shipped checkpoints, no override; of several runs of a row, the "
                 "one on the most episodes):", ""] + metrics_table(top)
        if seeded:
            block += ["", "Over exploration seeds (mean ± std):", ""] + seeded
        block += ["", "Failure analysis (fraction of episodes):", ""]
        block += failure_table(top)
        ptop = headline_perception(prows)
        if ptop:
            block += ["", "Maps and masks of the shipped checkpoints (`escape eval perception`; "
                      f"every checkpoint measured is in {out}):", ""]
            block += perception_table(ptop)
        put_in_readme(Path(a.readme), block)
    print(f"wrote {out} and {chart} from {len(rows)} summaries")


if __name__ == "__main__":
    main()
