"""Reading ALFRED trajectories and cutting them into the project's splits and episodes.

Two input formats are accepted everywhere (`--data PATH`):
  * a `.jsonl.gz` file, one trajectory per line (the compact format of the vendored copy);
  * an ALFRED `json_2.1.0/<split>` folder holding `<task>/<trial>/traj_data.json` files.
Without `--data`, the vendored copy in `escape_jax/data/alfred` is used.

Splits: `train` and `valid_seen` are ALFRED's. `dev_unseen` is this project's unseen split: the
train trajectories of `DEV_UNSEEN_FLOOR_PLANS` (one floor plan per room type), which are removed
from `train` for every kind of training. Any other split name refers to a file `<name>.jsonl.gz`
in the data folder.
"""

from __future__ import annotations

import dataclasses
import gzip
import json
import zlib
from pathlib import Path
from typing import Iterator

from escape_jax.errors import UserError

DATA_DIR = Path(__file__).resolve().parent.parent / "data" / "alfred"
LAYOUTS_DIR = DATA_DIR / "layouts"

# Held out of training: kitchen 22, living room 208, bedroom 306, bathroom 411. Chosen among the
# train floor plans with (almost) no valid_seen trajectories (FloorPlan22 has one, which
# therefore counts as unseen for the models; the official valid_seen split is left as it is).
DEV_UNSEEN_FLOOR_PLANS = ("FloorPlan22", "FloorPlan208", "FloorPlan306", "FloorPlan411")
SPLITS = ("train", "valid_seen", "dev_unseen")


def room_type(floor_plan: str) -> str:
    """ALFRED's room type from the floor-plan number (Kitchen 1-30, LivingRoom 201-230, ...)."""
    n = int(floor_plan.replace("FloorPlan", "").split("_")[0])
    return {0: "Kitchen", 2: "LivingRoom", 3: "Bedroom", 4: "Bathroom"}[n // 100]


def _read_jsonl(path: Path) -> Iterator[dict]:
    """The trajectories of a .jsonl(.gz) file. A file that is not gzip, is cut short or holds
    a line that is not JSON is a ValueError naming it: bad input, not a crash."""
    opener = gzip.open if path.suffix == ".gz" else open
    lineno = 0
    try:
        with opener(path, "rt", encoding="utf-8") as f:
            for lineno, line in enumerate(f, 1):
                if not line.strip():
                    continue
                try:
                    yield json.loads(line)
                except json.JSONDecodeError as e:
                    raise UserError(f"{path}:{lineno}: not a JSON trajectory ({e.msg}); each "
                                     f"line must be one trajectory object") from None
    except gzip.BadGzipFile:
        raise UserError(f"{path}: not a gzip file; compress it with gzip, or name it .jsonl "
                         f"if it holds plain JSON lines") from None
    except (EOFError, zlib.error):
        raise UserError(f"{path}: cut short or damaged after line {lineno}; copy or write "
                         f"the file again") from None
    except UnicodeDecodeError as e:
        raise UserError(f"{path}: not UTF-8 text at line {lineno + 1} ({e.reason}); give "
                         f"JSON lines of trajectories") from None


def read_json(path: Path):
    """One JSON file, or a ValueError naming it and saying what to do."""
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except json.JSONDecodeError as e:
        why = f"{e.msg}, line {e.lineno} column {e.colno}"
    except UnicodeDecodeError as e:
        why = f"not UTF-8 text: {e.reason}"
    raise UserError(f"{path}: not valid JSON ({why}); restore the file or point to another "
                     f"copy")


def _read_tree(folder: Path) -> Iterator[dict]:
    files = sorted(folder.glob("*/*/traj_data.json"))
    if not files:
        raise FileNotFoundError(f"{folder}: no <task>/<trial>/traj_data.json files")
    for f in files:
        traj = read_json(f)
        traj.setdefault("path", str(f.parent.relative_to(folder.parent)))
        traj.setdefault("split", folder.name)
        yield traj


def load_trajectories(split: str = "train", data: str | Path | None = None,
                      limit: int | None = None) -> list[dict]:
    """Trajectories of `split` from `data` (a .jsonl.gz, a json_2.1.0/<split> folder, or the
    vendored copy when None), in file order, at most `limit` of them."""
    if data is not None:
        path = Path(data)
        if not path.exists():
            raise FileNotFoundError(f"--data {path}: no such file or folder")
        stream = _read_tree(path) if path.is_dir() else _read_jsonl(path)
        split_filter = None
    else:
        source = "train" if split in ("train", "dev_unseen") else split
        path = DATA_DIR / f"{source}.jsonl.gz"
        if not path.exists():
            raise UserError(f"unknown split {split!r}; known: {SPLITS} "
                             f"(or any <name>.jsonl.gz in {DATA_DIR})")
        stream = _read_jsonl(path)
        split_filter = split
    out = []
    for traj in stream:
        if not isinstance(traj, dict) or "floor_plan" not in traj.get("scene", {}):
            raise UserError(f"{path}: a trajectory without scene.floor_plan "
                             f"({traj.get('task_id', '?') if isinstance(traj, dict) else 'not an object'})")
        fp = traj["scene"]["floor_plan"]
        if split_filter == "train" and fp in DEV_UNSEEN_FLOOR_PLANS:
            continue
        if split_filter == "dev_unseen" and fp not in DEV_UNSEEN_FLOOR_PLANS:
            continue
        out.append(traj)
        if limit is not None and len(out) >= limit:
            break
    return out


def source_name(split: str, data: str | Path | None = None) -> str:
    """What a figure was measured on, for its JSON line: the split, or the --data path that
    replaced it."""
    return split if data is None else str(data)


@dataclasses.dataclass(frozen=True)
class Episode:
    """One ALFRED episode: a trajectory with one of its human annotations."""

    traj: dict = dataclasses.field(repr=False, compare=False)
    ann_index: int
    task_id: str
    floor_plan: str
    task_type: str
    pddl_params: dict = dataclasses.field(compare=False)
    goal: str
    steps: tuple[str, ...]
    expert_length: int  # L*: number of expert low actions

    @property
    def init_action(self) -> dict:
        return self.traj["scene"]["init_action"]


def episodes(trajs: list[dict]) -> list[Episode]:
    """Every (trajectory, annotation) pair; a trajectory without a plan still gives episodes
    (L* = 0) so that test-style splits can be read."""
    out = []
    for traj in trajs:
        anns = traj.get("turk_annotations", {}).get("anns", [])
        low = traj.get("plan", {}).get("low_actions", [])
        for i, ann in enumerate(anns):
            out.append(Episode(
                traj=traj, ann_index=i, task_id=traj.get("task_id", ""),
                floor_plan=traj["scene"]["floor_plan"], task_type=traj.get("task_type", ""),
                pddl_params=traj.get("pddl_params", {}), goal=ann.get("task_desc", ""),
                steps=tuple(ann.get("high_descs", [])), expert_length=len(low),
            ))
    return out


def floor_plans(layouts: str | Path | None = None) -> list[str]:
    """The floor plans that have layouts in `layouts` (default: the vendored ones), by number."""
    folder = Path(layouts) if layouts is not None else LAYOUTS_DIR
    names = {f.name.rsplit("-", 1)[0] for f in folder.glob("FloorPlan*-layout.json")}
    return sorted(names, key=lambda n: (len(n), n))


def load_layout(floor_plan: str, layouts: str | Path | None = None) -> dict:
    """The reachable points, object types and openable poses of a floor plan."""
    folder = Path(layouts) if layouts is not None else LAYOUTS_DIR
    out = {}
    for key in ("layout", "objects", "openable"):
        f = folder / f"{floor_plan}-{key}.json"
        if not f.exists():
            raise FileNotFoundError(f"--layouts {folder}: missing {f.name}")
        out[key] = read_json(f)
    return out
