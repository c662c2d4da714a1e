"""Subgoal templates: a parse expanded into the interactions the agent must execute, in order.

The paper's table (appendix, "Templates on generating subgoals per task type") gives the verb-noun
skeleton per task type; ALFRED's expert plans say how each verb is carried out:
  * Put into an openable receptacle = Open, Put, Close (Fridge, Microwave, Cabinet, Drawer, Safe).
    Boxes are never opened: no train plan opens one (they start open), so Box is put into directly.
  * Heat = Open Microwave, Put, Close, ToggleOn, ToggleOff, Open, Pickup, Close.
  * Cool = Open Fridge, Put, Close, Open, Pickup, Close.
  * Clean = Put SinkBasin, ToggleOn Faucet, ToggleOff Faucet, Pickup.
  * Look = hold the object, ToggleOn the lamp (DeskLamp or FloorLamp: the toggle target).
  * Sliced target = Pickup Knife, Slice the whole object, put the knife down, Pickup the slice.
    The expert puts the knife wherever its planner likes (the parent in 303 of 828 train plans,
    else CounterTop, Fridge, Microwave, SinkBasin, ...); the template puts it on the parent when
    the parent accepts knives, else on a CounterTop. Either Knife or ButterKnife can slice.
Navigation (the table's GotoLocation) is not a subgoal here: the agent finds its targets itself.
What the templates cannot know is scene-dependent: opening the closed container the object
starts in, closing an open laptop before picking it up, and which receptacle gets the knife.
`agreement` measures how often the expansion equals the expert's interaction sequence, strictly
and with those scene-dependent steps normalised away.
"""

from __future__ import annotations

import collections
import dataclasses

from escape_jax.categories import OPENABLE, RECEPTACLE_OBJECTS, SLICE_OF, TASK_TYPES

ACTIONS = ("PickupObject", "PutObject", "OpenObject", "CloseObject", "ToggleObjectOn",
           "ToggleObjectOff", "SliceObject")
OPENED_TO_PUT = OPENABLE - {"Box"}
KNIFE = "Knife"
KNIFE_FALLBACK = "CounterTop"
ANY = "*"  # expert targets the template cannot predict (normalised sequences only)


@dataclasses.dataclass(frozen=True)
class Subgoal:
    """One interaction: an ALFRED interaction action on an object type."""

    action: str
    target: str

    def __post_init__(self):
        if self.action not in ACTIONS:
            raise ValueError(f"unknown subgoal action {self.action!r}; known: {ACTIONS}")
        if not self.target:
            raise ValueError(f"subgoal {self.action} has no target")

    def __str__(self) -> str:
        return f"{self.action}({self.target})"


def _put(rec: str) -> list[Subgoal]:
    if rec in OPENED_TO_PUT:
        return [Subgoal("OpenObject", rec), Subgoal("PutObject", rec), Subgoal("CloseObject", rec)]
    return [Subgoal("PutObject", rec)]


def knife_drop(parent: str) -> str:
    """Where the template puts the knife after slicing."""
    return parent if KNIFE in RECEPTACLE_OBJECTS.get(parent, ()) else KNIFE_FALLBACK


def _obtain(obj: str, sliced: bool, parent: str) -> list[Subgoal]:
    if not sliced:
        return [Subgoal("PickupObject", obj)]
    return ([Subgoal("PickupObject", KNIFE), Subgoal("SliceObject", obj)]
            + _put(knife_drop(parent)) + [Subgoal("PickupObject", SLICE_OF[obj])])


def expand(task_type: str, object_target: str, parent_target: str = "",
           mrecep_target: str = "", toggle_target: str = "",
           object_sliced: bool = False) -> tuple[Subgoal, ...]:
    """The interaction sequence for ALFRED parameters (the fields of pddl_params)."""
    if task_type not in TASK_TYPES:
        raise ValueError(f"unknown task type {task_type!r}; known: {TASK_TYPES}")
    if not object_target:
        raise ValueError(f"{task_type}: object_target is empty")
    if object_sliced and object_target not in SLICE_OF:
        raise ValueError(f"{object_target} cannot be sliced (sliceable: {sorted(SLICE_OF)})")
    need = {"look_at_obj_in_light": ("toggle_target",),
            "pick_and_place_with_movable_recep": ("parent_target", "mrecep_target")}
    args = {"parent_target": parent_target, "mrecep_target": mrecep_target,
            "toggle_target": toggle_target}
    for f in need.get(task_type, ("parent_target",)):
        if not args[f]:
            raise ValueError(f"{task_type} needs a {f}")
    held = SLICE_OF[object_target] if object_sliced else object_target
    out = _obtain(object_target, object_sliced, parent_target)
    if task_type == "look_at_obj_in_light":
        out += [Subgoal("ToggleObjectOn", toggle_target)]
    elif task_type == "pick_and_place_simple":
        out += _put(parent_target)
    elif task_type == "pick_two_obj_and_place":
        out += _put(parent_target) + [Subgoal("PickupObject", held)] + _put(parent_target)
    elif task_type == "pick_and_place_with_movable_recep":
        out += _put(mrecep_target) + [Subgoal("PickupObject", mrecep_target)] + _put(parent_target)
    elif task_type == "pick_heat_then_place_in_recep":
        m = "Microwave"
        out += [Subgoal("OpenObject", m), Subgoal("PutObject", m), Subgoal("CloseObject", m),
                Subgoal("ToggleObjectOn", m), Subgoal("ToggleObjectOff", m),
                Subgoal("OpenObject", m), Subgoal("PickupObject", held),
                Subgoal("CloseObject", m)] + _put(parent_target)
    elif task_type == "pick_cool_then_place_in_recep":
        f = "Fridge"
        out += [Subgoal("OpenObject", f), Subgoal("PutObject", f), Subgoal("CloseObject", f),
                Subgoal("OpenObject", f), Subgoal("PickupObject", held),
                Subgoal("CloseObject", f)] + _put(parent_target)
    else:  # pick_clean_then_place_in_recep
        out += [Subgoal("PutObject", "SinkBasin"), Subgoal("ToggleObjectOn", "Faucet"),
                Subgoal("ToggleObjectOff", "Faucet"), Subgoal("PickupObject", held)]
        out += _put(parent_target)
    return tuple(out)


def expand_params(task_type: str, pddl_params: dict) -> tuple[Subgoal, ...]:
    p = pddl_params
    return expand(task_type, p.get("object_target", ""), p.get("parent_target", ""),
                  p.get("mrecep_target", ""), p.get("toggle_target", ""),
                  bool(p.get("object_sliced", False)))


# ---- comparison with the expert plans ---------------------------------------------------------

def object_type(object_id: str) -> str:
    """ALFRED objectId -> type ('Sink|..|SinkBasin' -> SinkBasin, '..|AppleSliced_2' -> AppleSliced)."""
    parts = object_id.split("|")
    return parts[-1].split("_")[0] if len(parts) > 4 else parts[0]


def expert_interactions(traj: dict) -> tuple[Subgoal, ...]:
    """The interaction low actions of a trajectory's expert plan, as subgoals."""
    out = []
    for a in traj.get("plan", {}).get("low_actions", []):
        api = a["api_action"]
        if api["action"] not in ACTIONS:
            continue
        oid = api.get("receptacleObjectId") if api["action"] == "PutObject" else api.get("objectId")
        out.append(Subgoal(api["action"], object_type(oid)))
    return tuple(out)


def normalise(seq: tuple[Subgoal, ...]) -> tuple[tuple[str, str], ...]:
    """Removes the scene-dependent steps that no template can predict:
    Knife/ButterKnife are one; an Open X ... Close X with nothing put into X (X the container
    the object, the movable receptacle or the slicing happens in) is dropped; a Close of the very object picked up next (an
    open laptop) is dropped; the receptacle that gets the knife after slicing becomes ANY, with
    its Open/Close if any."""
    s = [(g.action, KNIFE if g.target == "ButterKnife" else g.target) for g in seq]
    # A container opened and closed again without anything put into it was only a source (the
    # object, the movable receptacle or the slicing happened inside it): drop its Open/Close.
    drop = set()
    for i, (a, t) in enumerate(s):
        if a != "OpenObject" or i in drop:
            continue
        for j in range(i + 1, min(i + 6, len(s))):
            if s[j] == ("PutObject", t):
                break
            if s[j] == ("CloseObject", t):
                drop |= {i, j}
                break
    s = [x for k, x in enumerate(s) if k not in drop]
    out = []
    for i, (a, t) in enumerate(s):
        if a == "CloseObject" and i + 1 < len(s) and s[i + 1] == ("PickupObject", t):
            continue  # closing the (open laptop) object itself before picking it up
        out.append((a, t))
    # The knife's drop after each slice (skip any repeat slicing of the same object).
    res, i = [], 0
    while i < len(out):
        res.append(out[i])
        if out[i][0] == "SliceObject":
            j = i + 1
            while j < len(out) and out[j][0] == "SliceObject":
                j += 1
            if j + 2 < len(out) and out[j][0] == "OpenObject" and out[j + 1][0] == "PutObject" \
                    and out[j + 2] == ("CloseObject", out[j][1]):
                res.append(("PutObject", ANY))
                i = j + 3
                continue
            if j < len(out) and out[j][0] == "PutObject":
                res.append(("PutObject", ANY))
                i = j + 1
                continue
            i = j
            continue
        i += 1
    return tuple(res)


def agreement(trajs: list[dict]) -> dict[str, dict[str, float]]:
    """Per task type: the fraction of expert plans equal to the template expansion of their own
    pddl_params, strictly and after `normalise`, and the number of plans."""
    n = collections.Counter()
    strict = collections.Counter()
    relaxed = collections.Counter()
    for t in trajs:
        tt = t.get("task_type", "")
        want = expand_params(tt, t["pddl_params"])
        got = expert_interactions(t)
        n[tt] += 1
        strict[tt] += got == want
        relaxed[tt] += normalise(got) == normalise(want)
    out = {tt: {"strict": strict[tt] / n[tt], "normalised": relaxed[tt] / n[tt],
                "plans": n[tt]} for tt in TASK_TYPES if n[tt]}
    total = sum(n.values())
    if total:
        out["all"] = {"strict": sum(strict.values()) / total,
                      "normalised": sum(relaxed.values()) / total, "plans": total}
    return out


def cli_agreement(split: str = "train", data: str | None = None, as_json: bool = True,
                  limit: int | None = None) -> int:
    """`escape eval templates`: agreement of the templates with the expert plans per task type."""
    import json

    from escape_jax.alfred.data import load_trajectories, source_name

    rates = agreement(load_trajectories(split, data, limit))
    for tt, r in rates.items():
        if as_json:
            for kind in ("strict", "normalised"):
                print(json.dumps({"name": f"template_agreement_{kind}",
                                  "split": source_name(split, data),
                                  "task_type": tt, "value": r[kind], "unit": "fraction",
                                  "plans": r["plans"]}))
        else:
            print(f"{tt:36s} {r['plans']:5d} plans  strict {r['strict']:.3f}  "
                  f"normalised {r['normalised']:.3f}")
    return 0
