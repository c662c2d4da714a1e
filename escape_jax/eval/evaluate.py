"""`escape evaluate`: the ESCAPE agent on ALFRED episodes of the embedded simulator.

An output folder holds one configuration: `config.json` (what was run), the episode lines
(`episodes.jsonl`, or `episodes.shard-I-of-N.jsonl` per shard) and, once complete,
`summary.json` with the metrics. A folder holding another configuration's lines (another
policy revision or perception checkpoint included: `folder_identity`) is refused,
and so are lines already there without `--resume`: nothing written is ever overwritten.
`escape evaluate merge DIR` checks the shards and writes the merged lines and summary.
"""

from __future__ import annotations

import dataclasses
import json
import sys
import time
from pathlib import Path

from escape_jax.agent.policy import REVISION
from escape_jax.errors import UserError
from escape_jax.eval import episodes as E

DEFAULT_EPISODES = None         # the whole split


@dataclasses.dataclass(frozen=True)
class EvalConfig:
    split: str = "valid_seen"
    data: str | None = None
    layouts: str | None = None
    episodes: int | None = DEFAULT_EPISODES
    perception: str = "escape"
    instructions: str = "steps"
    language: str = "parser"
    aep: bool = True
    seed: int = 0
    perception_dir: str | None = None
    monitor_dir: str | None = None
    parser_dir: str | None = None
    policy: dict | None = None          # PolicyConfig overrides (`--policy-set KEY=VALUE`)
    masks: str = "grounding"            # escape's mask rule (agent/perception.MASK_RULES)
    mask_cells: bool = False            # escape: masks lifted by predicted depth mark targets
    target_evidence: bool = False       # escape: the memory's lifted evidence marks targets
    nav_max: bool = False               # escape: walk on the map read without lift_share

    def policy_config(self, grid: int, cell: float):
        """The policy's settings: the defaults on the perception's grid, then `policy`."""
        from escape_jax.agent.policy import PolicyConfig
        from escape_jax.config import with_overrides

        return with_overrides(PolicyConfig(grid=grid, cell=cell), **(self.policy or {}))

    def check(self) -> None:
        from escape_jax.agent.perception import SOURCES
        from escape_jax.alfred.data import SPLITS

        if self.data is None and self.split not in SPLITS:
            raise UserError(f"unknown split {self.split!r}; known: {', '.join(SPLITS)} "
                             "(or give --data FILE)")
        if self.perception not in SOURCES:
            raise UserError(f"unknown --perception {self.perception!r}; known: "
                             f"{', '.join(SOURCES)}")
        if self.instructions not in ("steps", "goal"):
            raise UserError(f"--instructions must be steps or goal, got {self.instructions!r}")
        if self.language not in ("parser", "oracle"):
            raise UserError(f"--language must be parser or oracle, got {self.language!r}")
        for name in ("perception_dir", "monitor_dir", "parser_dir", "layouts"):
            path = getattr(self, name)
            if path is not None and not Path(path).exists():
                raise FileNotFoundError(f"--{name.replace('_', '-')} {path}: no such folder")
        fixed = sorted(set(self.policy or {}) & {"aep", "grid", "cell", "horizon_min",
                                                  "horizon_max"})
        if fixed:
            raise UserError(f"--policy-set cannot set {', '.join(fixed)}: --no-aep, the "
                             "perception's grid and the simulator set them")
        try:
            self.policy_config(100, 0.25)       # an unknown key or a bad value is refused here
        except ValueError as e:
            raise UserError(f"--policy-set: {e}") from None
        from escape_jax.agent.perception import MASK_RULES
        if self.masks not in MASK_RULES:
            raise UserError(f"--masks must be one of {', '.join(MASK_RULES)}, got {self.masks!r}")
        if self.mask_cells and self.perception not in ("escape", "gt-masks"):
            raise UserError(f"--mask-cells lifts the masks with escape's predicted depth; "
                            f"--perception {self.perception} has none")
        for flag, on in (("--target-evidence", self.target_evidence),
                         ("--nav-max", self.nav_max)):
            if on and self.perception not in ("escape", "gt-masks"):
                raise UserError(f"{flag} reads escape's memory; --perception "
                                f"{self.perception} has none")
        if self.masks != "grounding" and self.perception != "escape":
            raise UserError(f"--masks {self.masks} is a rule for escape's own masks; "
                            f"--perception {self.perception} has its own")
        if self.perception == "film":          # before any folder is written
            from escape_jax.agent.perception import check_film
            check_film(self.perception_dir)

    def default_out(self) -> Path:
        name = self.split if self.data is None else Path(self.data).stem
        tag = f"{name}-{self.perception}-{self.instructions}-{self.language}"
        tag += "" if self.aep else "-noaep"
        tag += "".join(f"-{k}{v}" for k, v in sorted((self.policy or {}).items()))
        tag += "" if self.masks == "grounding" else f"-masks{self.masks}"
        tag += "-maskcells" if self.mask_cells else ""
        tag += "-targetevidence" if self.target_evidence else ""
        tag += "-navmax" if self.nav_max else ""
        tag += f"-s{self.seed}" + (f"-n{self.episodes}" if self.episodes else "")
        return Path("runs/evaluate") / tag


def _lines_file(out: Path, shard: tuple[int, int]) -> Path:
    return out / ("episodes.jsonl" if shard[1] == 1 else
                  f"episodes.shard-{shard[0]}-of-{shard[1]}.jsonl")


def read_lines(path: Path) -> list[dict]:
    """The complete lines of an episodes file (a line cut by a crash is dropped)."""
    if not path.exists():
        return []
    out = []
    for raw in path.read_text().splitlines():
        try:
            out.append(json.loads(raw))
        except json.JSONDecodeError:
            continue
    return out


def folder_identity(cfg: EvalConfig) -> dict:
    """What a folder's lines are run with, its `config.json`: the configuration, the policy's
    revision and the perception checkpoint read (the shipped one changes between releases).
    Resuming, reusing or merging lines of another identity would mix two agents."""
    return {**dataclasses.asdict(cfg), "policy_revision": REVISION,
            "checkpoint": checkpoint_name(cfg), "monitor": monitor_name(cfg)}


def read_identity(folder: Path) -> dict:
    """A folder's `config.json`; a configuration field it lacks (the folder is older than the
    field) was run with that field's default."""
    have = json.loads((folder / "config.json").read_text())
    return {**{f.name: f.default for f in dataclasses.fields(EvalConfig)}, **have}


def _prepare(out: Path, cfg: EvalConfig, shard, resume: bool) -> list[dict]:
    """Create or check the output folder; the lines already written (empty unless resuming)."""
    want = folder_identity(cfg)
    cfg_file = out / "config.json"
    if cfg_file.exists():
        have = read_identity(out)
        diff = sorted(k for k in set(want) | set(have) if want.get(k) != have.get(k))
        if diff:
            raise UserError(f"{out} holds the lines of another configuration (differs in "
                             f"{', '.join(diff)}); use another --out")
    path = _lines_file(out, shard)
    done = read_lines(path)
    if done and not resume:
        raise UserError(f"{path} already holds {len(done)} episodes; pass --resume to go on "
                         f"or use another --out")
    out.mkdir(parents=True, exist_ok=True)
    cfg_file.write_text(json.dumps(want, indent=1))
    if path.exists():                    # drop a half-written last line before appending
        path.write_text("".join(json.dumps(l) + "\n" for l in done))
    return done


def reuse_lines(src, cfg: EvalConfig, ids: set[str]) -> list[dict]:
    """The lines of `src` (a run of the same configuration on other episodes, `--episodes`
    alone may differ) for the episodes `ids`: a subset's figures without running it again."""
    src = Path(src)
    if not (src / "config.json").exists():
        raise UserError(f"--reuse {src}: no config.json (not an escape evaluate folder)")
    have, want = read_identity(src), folder_identity(cfg)
    diff = sorted(k for k in set(want) | set(have) if k != "episodes"
                  and want.get(k) != have.get(k))
    if diff:
        raise UserError(f"--reuse {src}: another configuration (differs in {', '.join(diff)})")
    lines = [l for f in sorted(src.glob("episodes*.jsonl")) for l in read_lines(f)]
    return [l for l in lines if l["id"] in ids]


def main(cfg: EvalConfig, out=None, batch: int = 1, shard=(0, 1), resume: bool = False,
         video=None, as_json: bool = False, quiet: bool = False, reuse=None) -> int:
    from escape_jax.agent import perception as P
    from escape_jax.progress import Progress

    cfg.check()
    out = Path(out) if out else cfg.default_out()
    specs, sim = E.alfred_specs(cfg.split, cfg.data, cfg.layouts)
    chosen = E.select(specs, cfg.episodes, shard)
    done = _prepare(out, cfg, shard, resume)
    path = _lines_file(out, shard)
    if reuse:
        more = reuse_lines(reuse, cfg, {s.id for s in chosen} - {l["id"] for l in done})
        with path.open("a") as f:
            f.writelines(json.dumps(l) + "\n" for l in more)
        done += more
    seen = {l["id"] for l in done}
    todo = [s for s in chosen if s.id not in seen]
    source = P.load(cfg.perception, sim, cfg.perception_dir, cfg.monitor_dir, cfg.masks,
                    cfg.mask_cells, cfg.target_evidence, cfg.nav_max)
    expert = E.ExpertLengths(Path("runs/cache") / f"expert-{specs[0].split}.jsonl")
    lines = list(done)
    t0 = time.time()

    with Progress(len(chosen), f"evaluate {cfg.perception}", quiet=quiet,
                  start=len(done)) as bar:

        def write(line):
            with path.open("a") as f:
                f.write(json.dumps(line) + "\n")
            lines.append(line)
            hours = max(time.time() - t0, 1e-6) / 3600
            bar.update(1, sr=sum(l["success"] for l in lines) / len(lines),
                       eps_per_h=(len(lines) - len(done)) / hours)

        if todo:
            E.run(todo, source, language=cfg.language, instructions=cfg.instructions, aep=cfg.aep,
                  seed=cfg.seed, batch=batch, sim_cfg=sim, parser_dir=cfg.parser_dir,
                  policy_cfg=cfg.policy_config(source.grid, source.cell),
                  expert=expert, on_line=write, video_dir=video)
    if shard[1] > 1:
        print(f"shard {shard[0]}/{shard[1]}: {len(lines)} episodes in {path}; "
              f"`escape evaluate merge {out}` once every shard is done", file=sys.stderr)
        return 0
    return _report(out, cfg, lines, as_json)


def checkpoint_name(cfg: EvalConfig) -> str | None:
    """The perception checkpoint a learned source read: its meta's `name` (set when it was
    shipped) or its folder's name; None for the oracle."""
    from escape_jax.eval.run_perception import shipped_perception
    from escape_jax.train.checkpoint import read_meta

    if cfg.perception == "oracle":
        return None
    folder = Path(cfg.perception_dir or shipped_perception(cfg.perception))
    return read_meta(folder).get("name", folder.name)


def monitor_name(cfg: EvalConfig) -> str | None:
    """The monitor checkpoint a learned source read (its meta's `name` or folder's name), so
    that shipping another monitor to the same folder cannot be resumed into old lines."""
    from escape_jax.train.checkpoint import SHIPPED, read_meta

    if cfg.perception == "oracle":
        return None
    folder = Path(cfg.monitor_dir or SHIPPED / "monitor_cpu")
    return read_meta(folder).get("name", run_name(folder))


def run_name(folder: Path) -> str:
    """A checkpoint folder's label: RUN for RUN/export (train.export's habit), else its name."""
    return folder.parent.name if folder.name == "export" else folder.name


def _report(out: Path, cfg: EvalConfig, lines: list[dict], as_json: bool,
            identity: dict | None = None) -> int:
    """Summary and metric lines of `lines`, run with `identity` (default: today's)."""
    identity = identity or folder_identity(cfg)
    summary = E.summarise(lines)
    summary["config"] = dataclasses.asdict(cfg)
    summary["checkpoint"] = (identity["checkpoint"] if "checkpoint" in identity
                             else checkpoint_name(cfg))
    if "monitor" in identity:            # folders before 2026-12-24 evening did not record it
        summary["monitor"] = identity["monitor"]
    if identity.get("policy_revision"):  # folders before 2026-12-24 did not record it
        summary["policy"] = identity["policy_revision"]
    (out / "summary.json").write_text(json.dumps(summary, indent=1))
    flags = [f for f, on in (("ORACLE perception", cfg.perception == "oracle"),
                             ("GT masks", cfg.perception == "gt-masks"),
                             ("oracle language", cfg.language == "oracle")) if on]
    if as_json:
        for line in E.metric_lines(summary, dataclasses.asdict(cfg)):
            print(json.dumps(line))
    else:
        print(f"{cfg.split} {cfg.perception} {cfg.instructions} {cfg.language}"
              f"{'' if cfg.aep else ' w/o AEP'}{' [' + ', '.join(flags) + ']' if flags else ''}"
              f": {summary['episodes']} episodes, parse accuracy {summary['parse_accuracy']:.3f}")
        print(E.format_table(summary))
        print(f"lines in {out}")
    return 0


def expert(cfg: EvalConfig, as_json: bool = False) -> int:
    """`escape evaluate --expert`: the full-knowledge expert on the same episodes, through the
    same metrics (its runs are cached per task under runs/cache)."""
    cfg.check()
    specs, sim = E.alfred_specs(cfg.split, cfg.data, cfg.layouts)
    chosen = E.select(specs, cfg.episodes)
    cache = E.ExpertLengths(Path("runs/cache") / f"expert-{specs[0].split}.jsonl")
    cache.ensure(chosen, E._env(sim), quiet=False)
    summary = E.summarise(E.expert_lines(chosen, cache, specs[0].split))
    base = {**dataclasses.asdict(cfg), "perception": "expert", "language": "oracle"}
    summary["config"] = base
    out = cfg.default_out().with_name(f"{specs[0].split}-expert"
                                      + (f"-n{cfg.episodes}" if cfg.episodes else ""))
    out.mkdir(parents=True, exist_ok=True)
    (out / "summary.json").write_text(json.dumps(summary, indent=1))
    if as_json:
        for line in E.metric_lines(summary, base):
            print(json.dumps(line))
    else:
        print(f"{cfg.split} expert (full knowledge, true parameters): "
              f"{summary['episodes']} episodes")
        print(E.format_table(summary))
    return 0


def merge(out, as_json: bool = False) -> int:
    """Combine the shards of a folder: every shard must be complete."""
    out = Path(out)
    cfg_file = out / "config.json"
    if not cfg_file.exists():
        raise FileNotFoundError(f"{out}: no config.json (not an escape evaluate folder)")
    identity = read_identity(out)
    names = {f.name for f in dataclasses.fields(EvalConfig)}
    cfg = EvalConfig(**{k: v for k, v in identity.items() if k in names})
    files = sorted(out.glob("episodes.shard-*-of-*.jsonl"))
    if not files:
        raise UserError(f"{out}: no shard files (episodes.shard-I-of-N.jsonl) to merge")
    n = {int(f.stem.split("-of-")[1]) for f in files}
    if len(n) != 1:
        raise UserError(f"{out}: shards of different counts {sorted(n)}")
    n = n.pop()
    specs, _ = E.alfred_specs(cfg.split, cfg.data, cfg.layouts)
    lines, missing = [], []
    for i in range(n):
        want = {s.id for s in E.select(specs, cfg.episodes, (i, n))}
        got = read_lines(_lines_file(out, (i, n)))
        have = {l["id"] for l in got}
        if want - have:
            missing.append(f"shard {i}/{n}: {len(want - have)} of {len(want)} episodes missing")
        lines += got
    if missing:
        raise UserError(f"{out}: incomplete; " + "; ".join(missing) + " (rerun them with "
                         "--resume --shard I/N)")
    order = {s.id: k for k, s in enumerate(specs)}
    lines.sort(key=lambda l: order.get(l["id"], 0))
    (out / "episodes.jsonl").write_text("".join(json.dumps(l) + "\n" for l in lines))
    return _report(out, cfg, lines, as_json, identity)
