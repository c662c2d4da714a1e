"""The Adaptive Execution Policy (paper 3.3): explore, approach, interact, fall back.

Thin Python over NumPy, one instance per episode. A step is

    policy.observe(last_ok)        the last action's success flag moves the pose, ends subgoals
    classes = policy.wants()       the classes whose maps and masks the next View must hold
    action, mask = policy.decide(view)

so that perception maps each frame at the pose the agent believes it was taken from. What it
does with the View (the map's navigable cells, the asked classes' maps and masks, the
monitor's vector):

  scan       four 90-degree turns at the start at `scan_horizon` (30: the top of the view is
             level, so a microwave over the stove shows), then walking at `walk_horizon` (45)
  explore    random navigable destinations (those next to unmapped cells first), BFS routes,
             until the current subgoal's target class shows in the map; a look around at each
  approach   the target's most probable cell, the navigable cells within `reach` of it, a
             BFS route to the nearest; on arrival, turn to it and tilt to the horizon ALFRED's
             expert uses for that type, then look up and down around it
  preempt    the reactive local monitor is read every step: when it says a target class is
             manipulable here and its mask is in view, the plan is dropped and the agent
             interacts now (`aep=False`: only at the end of a route, the paper's "w/o AEP")
  fall back  a failed interaction marks the cell it was tried from; the target is tried from
             another cell, then the next-best target cell, while exploration resumes when no
             target is left; an Open, Close or ToggleOff that fails twice is skipped (the
             receptacle was probably in that state already)
  search     a target that can be put away (a pickupable: to pick up, slice, or put into) still
             unseen after `explore_budget` destinations is looked for inside the closed
             receptacles of the map (opened, looked into, closed again); a sink basin not
             in the map is looked for by its faucet
  inspect    (`inspect_limit` > 0) a target still unseen after `inspect_after` destinations is
             looked for first on the open receptacles where ALFRED's expert finds its type
             (`priors.WHERE_FOUND`: a knife on a counter top or a dining table), most likely
             type first, the nearest of its unsearched mapped cells, up to `inspect_limit`
             of them a subgoal: the agent stands by the cell, faces it and looks around, so
             that the map sees it from close by (a small thing is a few pixels from across
             the room); it acts when the monitor says the target is manipulable there, or
             approaches the target once the map holds it, as everywhere else (a mask alone
             is not trusted: the learned masks fire on other things)
  give up    Stop after `give_up_after` destinations
  steady     a learned map changes its mind from one view to the next (a cell is free
             floor seen one way and furniture the other, a target cell is likelier than
             another from one heading only). Target cells are kept once seen (until given
             up); and when the agent has neither moved nor interacted for `stuck_after`
             steps (replanning at every turn), it trusts its plans for the rest of the
             episode: a route and its target are dropped only when a MoveAhead fails or the
             route would enter a cell bumped into. A route dropped before it moved is no
             exploration destination; once two were (a sway), routes are read on the map for
             their first `check_ahead` moves only, farther cells as the agent comes close
  target     a cell is the target's when its map probability is over `target_threshold`
             (0.3: a calibrated map rarely puts a small object over 0.5)

It never reads the world: only Views, its own integrated pose and the success flags.
"""

from __future__ import annotations

import collections
import dataclasses

import cv2
import numpy as np

from escape_jax import categories as cat
from escape_jax.agent.navigation import NavMap, disk, facing_yaw, frontier, turn_actions
from escape_jax.agent.perception import THRESHOLD
from escape_jax.agent.pose import START_HORIZON, Pose
from escape_jax.agent.priors import interaction_horizon, likely_places
from escape_jax.expert import nav as navlib

MOVE, STOP = navlib.MOVE, "Stop"
SKIPPABLE = ("OpenObject", "CloseObject", "ToggleObjectOff")
SEARCHED = np.array([cat.CLASS_ID[t] for t in ("Fridge", "Cabinet", "Drawer", "Microwave",
                                                "Safe")])
ALTERNATES = {"Knife": "ButterKnife", "ButterKnife": "Knife"}   # either slices
PROXIES = {"SinkBasin": "Faucet", "Faucet": "SinkBasin"}
K = 3   # classes asked of perception per step
# The date of the last change to what the policy does; run summaries record it. Runs before
# 2026-12-22 lack the steady-map rules, which change nothing on the oracle's map; before
# 2026-12-23, the near-only route checks, the destinations counted only when a route moved
# and the target threshold of 0.3 (these change 7 of 64 oracle valid_seen episodes).
REVISION = "2026-12-23"


@dataclasses.dataclass(frozen=True)
class PolicyConfig:
    aep: bool = True
    grid: int = 100
    cell: float = 0.25
    walk_horizon: int = 45
    scan_horizon: int = 30        # the initial scan and the look-arounds: high things show
    reach: float = 1.0            # metres from the target cell a stand may be (paper: 1 m)
    explore_min: float = 1.5      # metres: exploration destinations at least this far
    explore_turns: int = 3        # RotateRight at each exploration destination
    explore_budget: int = 8       # destinations before closed receptacles are searched
    give_up_after: int = 40       # destinations in all before the agent stops
    look_offsets: tuple[int, ...] = (0, -15, 15, -30, -45, -60)  # around the type's horizon
    stands_per_target: int = 2    # failed stands before a target cell is given up
    skip_after: int = 2           # failures of an Open/Close/ToggleOff before it is skipped
    min_mask_px: int = 20         # smallest mask component worth acting on (at 300 x 300)
    stuck_after: int = 30         # steps without moving or interacting: trust the plan
    sway_after: int = 2           # routes dropped before a MoveAhead: read the map near only
    check_ahead: int = 3          # ... for the route's first MoveAheads (the cells seen best)
    target_threshold: float = 0.3  # a target cell: its map probability above this
    inspect_limit: int = 0        # likely receptacles inspected a subgoal (0: off)
    inspect_after: int = 1        # destinations explored before the first inspection
    act_within: float = 0.0       # metres: act only on a mask whose median depth is within
                                  # this (0: off; the simulator's reach is 1.5 m)
    horizon_min: int = -30
    horizon_max: int = 60

    def least_mask_px(self, pixels: int) -> float:
        """The smallest mask component worth acting on in a frame of `pixels` pixels."""
        return self.min_mask_px * pixels / 90000.0

    def __post_init__(self):
        if not 0.0 < self.target_threshold < 1.0:
            raise ValueError(f"target_threshold must lie in (0, 1), got {self.target_threshold}")
        if self.inspect_limit < 0 or self.inspect_after < 0:
            raise ValueError(f"inspect_limit and inspect_after must be >= 0, got "
                             f"{self.inspect_limit}, {self.inspect_after}")
        if self.act_within < 0:
            raise ValueError(f"act_within must be >= 0 (0: off), got {self.act_within}")
        if self.grid < 8 or self.cell <= 0 or self.reach <= 0:
            raise ValueError(f"grid >= 8, cell > 0 and reach > 0 needed; got {self.grid}, "
                             f"{self.cell}, {self.reach}")


def class_of(type_name: str) -> int:
    """The map class of a subgoal target type (-1 for none)."""
    return cat.CLASS_ID.get(type_name, -1)


class Policy:
    """One episode's policy state."""

    def __init__(self, subgoals, cfg: PolicyConfig | None = None, seed: int = 0,
                 task_type: str = "", start_horizon: int = START_HORIZON):
        self.cfg = cfg or PolicyConfig()
        self.subgoals = [(g.action, g.target) for g in subgoals]
        self.task_type = task_type
        self.rng = np.random.default_rng(seed)
        self.pose = Pose(horizon=start_horizon)
        self.nav = NavMap(self.cfg.grid)
        self.nav.stand(self._cell())
        g = self.cfg.grid
        self.k = 0
        self.queue: collections.deque = collections.deque()
        self.route: list[str] = []
        self.route_kind = ""
        self.target_cell = None
        self.last = None             # (action, kind) just issued
        self.asked = (-1,) * K       # the classes the coming View holds
        self.done, self.ended_by = False, ""
        self.stats = collections.Counter()
        self.put_at = None           # the cell the last PutObject aimed at
        self.acted_cell = None       # the cell the last interaction aimed at
        self.acted_on = ()           # the classes it meant to act on (a search: the receptacle)
        self.put_cells = None        # pick_two: where the first object went
        self.search = None           # {"cls", "cell", "stage": open | check | close | look}
        self.searched = np.zeros((g, g), bool)
        self.seen = [False] * len(self.subgoals)
        self.idle = 0                # steps since the last successful move or interaction
        self.moved = True            # a MoveAhead succeeded since the last route was planned
        self.dropped = 0             # routes dropped by the map before a MoveAhead of theirs
        self.mode = "scan"
        self._new_subgoal()
        self.queue.extend(navlib.look_actions(self.pose.horizon, self.cfg.scan_horizon))
        self.queue.extend([navlib.RIGHT] * 4)

    # -- the step ------------------------------------------------------------------------------
    def subgoal(self):
        return self.subgoals[self.k] if self.k < len(self.subgoals) else None

    @property
    def trust_plan(self) -> bool:
        """Routes are checked against bumps only (the map changed its mind too often)."""
        return "trusted_after" in self.stats

    def pose_array(self) -> np.ndarray:
        return self.pose.array(self.cfg.cell)

    def wants(self) -> tuple[int, ...]:
        """The K classes the next View must hold: the target and its alternate (or, while
        searching, the receptacle and the target) and the context class (`_context`)."""
        if self.search is not None:
            self.asked = (self.search["cls"], self.targets()[0], -1)
        else:
            ctx = self._context()[0]
            self.asked = self.targets() + (ctx if ctx >= 0 else self._proxy(),)
        return self.asked

    def _proxy(self) -> int:
        """A class standing next to the target, to look for it by when the map does not
        show it: a basin sunk in a counter shows from close by only, its faucet from afar."""
        g = self.subgoal()
        return class_of(PROXIES.get(g[1], "")) if g is not None else -1

    def observe(self, last_ok: bool) -> None:
        """Take in the success flag of the action `decide` returned last."""
        if self.last is None:
            return
        action, kind = self.last
        self.last = None
        self.stats["actions"] += 1
        ok = bool(last_ok)
        self.idle = 0 if (ok and action == MOVE) or kind in ("subgoal", "search") else self.idle + 1
        if self.idle >= self.cfg.stuck_after and not self.trust_plan:
            self.stats["trusted_after"] = self.stats["actions"]
        self.moved |= ok and action == MOVE
        if action == MOVE and not ok:
            self.nav.bump(self.nav.cell(*self.pose.ahead()))
            self.route = []
            self.stats["nav_failures"] += 1
        self.pose = self.pose.after(action, ok)
        self.nav.stand(self._cell())
        if kind == "subgoal":
            self._subgoal_done() if ok else self._subgoal_failed()
        elif kind == "search":
            self._search_step(ok)

    def decide(self, view):
        """(action, mask or None) given the View of the current frame."""
        if self.done or self.k >= len(self.subgoals):
            self.done, self.ended_by = True, self.ended_by or "stop"
            return self._issue(STOP)
        self.nav.update(view.navigable, view.top != 255, view.obstacle)
        for _ in range(8):                   # the plan may change a few times in one step
            out = self._think(view)
            if out is not None:
                return out
        return self._issue(navlib.RIGHT)

    def _think(self, view):
        """An action, or None when the state changed and the step must be thought again."""
        if self.mode == "scan":
            if self.queue:
                return self._issue(self.queue.popleft())
            self.mode = ""
        if self.search is not None and self.search["stage"] == "check":
            self._check_search(view)
        action, classes, kind = self._interaction()
        mask = self._mask(view, classes)
        if mask is not None and self._may_interact(view, classes) and self._near(view, mask):
            self.acted_cell = self._cell_under(view, classes, mask)
            self.acted_on = tuple(classes)
            if self._looking():              # the monitor: the target is right here
                self.stats["found_inspecting"] += 1
                self._end_search()
            return self._issue(action, mask, kind)
        if self.queue:
            return self._issue(self.queue.popleft())
        if self.mode == "arrive":
            if self._look_next():
                return None
            self._stand_failed()
            return None
        return self._navigate(view)

    def _issue(self, action, mask=None, kind=""):
        self.last = (action, kind)
        return action, mask

    # -- reading the View ----------------------------------------------------------------------
    def _slots(self, classes) -> list[int]:
        """View slots holding these classes (a class the View was not asked for is absent)."""
        return [i for i, c in enumerate(self.asked) if c >= 0 and c in classes]

    def _mask(self, view, classes):
        """The largest connected part of the classes' masks (parts standing on the avoided
        class left out), or None when nothing big enough is in view."""
        slots = self._slots(classes)
        if not slots:
            return None
        m = np.any(view.masks[slots], 0)
        if not m.any():
            return None
        ctx, how = self._context() if self.search is None else (-1, "")
        ctx_slot = self._slots((ctx,)) if ctx >= 0 else []
        other = view.masks[ctx_slot[0]] if ctx_slot else None
        if how == "avoid" and not self._near_put():
            other = None
        n, labels, stats, _ = cv2.connectedComponentsWithStats(m.astype(np.uint8), 8)
        least = self.cfg.least_mask_px(m.size)
        parts = [labels == i for i in np.argsort(-stats[1:, cv2.CC_STAT_AREA], kind="stable") + 1
                 if stats[i, cv2.CC_STAT_AREA] >= least]
        if other is not None and how == "avoid":
            parts = [p for p in parts if _around(p, other) <= 0.1]
        elif other is not None:          # prefer: the part most inside (or holding) the class
            score = [_around(p, other) for p in parts]
            parts = [p for sc, p in sorted(zip(score, parts), key=lambda x: -x[0])
                     if sc > 0 or not self._back_out()]    # taken back out: from in there
        return parts[0] if parts else None

    def _looking(self) -> bool:
        """An inspection: a search that looks at a receptacle for the target, opening nothing."""
        return self.search is not None and self.search["stage"] == "look"

    def _may_interact(self, view, classes) -> bool:
        if self.search is not None and self.search["stage"] == "check":
            return False
        if (self.search is None or self._looking()) and self.bad_stands[self._cell()]:
            return False                     # it failed from here already: try elsewhere
        if self.mode == "arrive" and not self._looking():
            return True                      # at a stand the map chose: act on the mask
        if not self.cfg.aep or self.mode == "scan":
            return False
        return any(view.manipulable[c] > THRESHOLD for c in classes if c >= 0)

    def _near(self, view, mask) -> bool:
        """The mask's object is within `act_within` by the View's depth (always, when off)."""
        if self.cfg.act_within <= 0:
            return True
        d = float(np.median(view.depth[mask].astype(np.float32)))
        if np.isnan(d):
            raise ValueError("act_within reads the View's depth: this perception has none")
        return d <= self.cfg.act_within

    def _target_cells(self, view):
        if self.search is not None:
            return disk(self.cfg.grid, self.search["cell"], 0)
        slots = self._slots(self.targets())
        if not slots:
            return np.zeros((self.cfg.grid, self.cfg.grid), bool)
        probs = np.max(view.class_map[slots], 0)
        self.best_prob = max(self.best_prob, float(probs.max()))
        self.target_seen |= probs > self.cfg.target_threshold
        cells = self.target_seen.copy()
        ctx, how = self._context()
        if how == "avoid":
            cells &= ~self.put_cells
        elif how == "prefer" and self._back_out():
            cells |= disk(self.cfg.grid, self.put_at, 1)     # it is where it was put
        proxy = self._slots((self._proxy(),)) if ctx < 0 and self._proxy() >= 0 else []
        if proxy and not (cells & ~self.suppress).any():
            cells = view.class_map[proxy[0]] > self.cfg.target_threshold
        return cells & ~self.suppress

    def _back_out(self) -> bool:
        """The target is the object the last PutObject put away (heat, cool, clean)."""
        g = self.subgoal()
        done = [t for a, t in self.subgoals[:self.k] if a == "PickupObject"]
        return self.put_at is not None and g is not None and bool(done) and g[1] == done[-1]

    def _target_probs(self, view, cells):
        """How much each target cell is wanted: its probability, plus one where the context
        class to prefer is mapped too (the slice inside the fridge, not those on the table)."""
        slots = self._slots(self.targets())
        if self.search is not None or not slots:
            return cells.astype(np.float32)
        probs = np.max(view.class_map[slots], 0)
        ctx, how = self._context()
        ctx_slot = self._slots((ctx,)) if how == "prefer" else []
        if ctx_slot:
            probs = probs + (view.class_map[ctx_slot[0]] > THRESHOLD)
        if how == "prefer" and self._back_out():
            probs = probs + 2.0 * disk(self.cfg.grid, self.put_at, 1)
        return probs

    # -- subgoals -------------------------------------------------------------------------------
    def targets(self) -> tuple[int, int]:
        """The current subgoal's target class and its alternate (-1: none)."""
        g = self.subgoal()
        if g is None:
            return (-1, -1)
        return (class_of(g[1]), class_of(ALTERNATES.get(g[1], "")))

    def _context(self) -> tuple[int, str]:
        """(class, "prefer" | "avoid") that decides between several parts of a target mask:
        an object picked back out of where it was put (heat, cool, clean) is the part in that
        receptacle; a movable receptacle picked up with something in it, the part holding
        that thing; pick_two's second object, near where the first was put, is no part
        touching the parent receptacle."""
        g = self.subgoal()
        if g is None or g[0] != "PickupObject":
            return -1, ""
        if self.task_type == "pick_two_obj_and_place" and self.put_cells is not None:
            return class_of(self._put_target()), "avoid"
        done = self.subgoals[:self.k]
        puts = [i for i, (a, _) in enumerate(done) if a == "PutObject"]
        picks = [i for i, (a, _) in enumerate(done) if a == "PickupObject"]
        if not puts or (picks and picks[-1] > puts[-1]) or not picks:
            return -1, ""
        held, recep = done[picks[-1]][1], done[puts[-1]][1]
        if g[1] == held:
            return class_of(recep), "prefer"
        if g[1] == recep:
            return class_of(held), "prefer"
        return -1, ""

    def _put_target(self) -> str:
        return next(t for a, t in self.subgoals if a == "PutObject")

    def _near_put(self) -> bool:
        """Within reach of where pick_two's first object was put."""
        if self.put_cells is None:
            return False
        c = np.argwhere(self.put_cells).mean(0)
        return float(np.hypot(*(np.array(self._cell()) - c))) * self.cfg.cell <= 1.5

    def _interaction(self):
        """(action, target classes, kind) of the next interaction (inspecting: the subgoal's)."""
        if self.search is not None and not self._looking():
            action = "CloseObject" if self.search["stage"] == "close" else "OpenObject"
            return action, (self.search["cls"],), "search"
        return self.subgoals[self.k][0], self.targets(), "subgoal"

    def _new_subgoal(self) -> None:
        g = self.cfg.grid
        self.suppress = np.zeros((g, g), bool)
        self.target_seen = np.zeros((g, g), bool)   # the target's cells in any View so far
        self.best_prob = 0.0                         # the target's highest map probability
        self.bad_stands = np.zeros((g, g), bool)
        self.stand_fails = collections.Counter()
        self.attempts = 0
        self.explored = 0
        self.inspected = 0
        self.looks: list[int] = []

    def _subgoal_done(self) -> None:
        action, _ = self.subgoals[self.k]
        if action == "PutObject":
            self.put_at = self._focus()
            if self.task_type == "pick_two_obj_and_place" and self.put_cells is None:
                self.put_cells = disk(self.cfg.grid, self.put_at, 2)
        before = self.targets()
        self.k += 1
        self._new_subgoal()
        self.route, self.queue = [], collections.deque()
        if self.k < len(self.subgoals) and self.targets() == before:
            self._arrive_here()              # Open -> Put -> Close: the target is right here
        else:
            self.mode = ""

    def _subgoal_failed(self) -> None:
        self.stats["interaction_failures"] += 1
        self.attempts += 1
        if self.subgoals[self.k][0] in SKIPPABLE and self.attempts >= self.cfg.skip_after:
            self.stats["skipped"] += 1
            self._subgoal_done()
            return
        self._stand_failed()
        self.route, self.queue = [], collections.deque()

    # -- navigating -----------------------------------------------------------------------------
    def _cell(self):
        return self.nav.cell(self.pose.ix, self.pose.iz)

    def _focus(self):
        """The cell the last interaction acted on (`_cell_under`)."""
        return self.acted_cell

    def _cell_under(self, view, classes, mask):
        """The map cell an interaction acts on: of the class's cells within the 1.5 m reach,
        the one whose bearing is nearest the mask's (its centroid's column over the 60-degree
        view), nearer first; two cells ahead when the map has none there."""
        here = np.array(self._cell())
        slots = self._slots(classes)
        reach = 1.5 / self.cfg.cell
        cells = np.zeros_like(self.nav.visited)
        if slots:
            cells = (np.max(view.class_map[slots], 0) > self.cfg.target_threshold) & disk(
                self.cfg.grid, tuple(here), reach)
        ahead = np.array(self.nav.cell(*self.pose.ahead())) - here
        if not cells.any():
            return tuple(int(v) for v in here + 2 * ahead)
        cols = np.nonzero(mask)[1]
        off = (cols.mean() / mask.shape[1] - 0.5) * 60.0          # degrees right of the axis
        idx = np.argwhere(cells)
        d = idx - here
        bearing = np.degrees(np.arctan2(d[:, 0], d[:, 1])) - self.pose.yaw
        gap = np.abs((bearing - off + 180) % 360 - 180)
        best = idx[np.lexsort((np.hypot(*d.T), np.round(gap / 10)))[0]]
        return tuple(int(v) for v in best)

    def _node(self):
        c = self._cell()
        return (c[0], c[1], self.pose.heading)

    def _navigate(self, view):
        targets = self._target_cells(view)
        if targets.any():
            if self.search is None:
                self.seen[self.k] = True
            return self._approach(view, targets)
        if self.search is not None:          # nowhere to stand by the receptacle
            self._end_search()
            return None
        return self._explore(view)

    def _follow(self):
        """The route's next action, walking at the walking horizon."""
        if self.pose.horizon != self.cfg.walk_horizon:
            return self._issue(navlib.look_actions(self.pose.horizon, self.cfg.walk_horizon)[0])
        return self._issue(self.route.pop(0))

    def _route_ok(self, kind) -> bool:
        """The route of this kind goes on: every MoveAhead still lands on an open cell (when
        trusting the plan: on a cell not bumped into; once the map has made the agent drop
        `sway_after` routes before a MoveAhead, only the first `check_ahead` MoveAheads are
        read on the map, the farther cells as the agent comes close and sees them best)."""
        if self.route_kind != kind or not self.route:
            return False
        ahead = self.cfg.check_ahead if "near_checks_after" in self.stats else None
        if self.nav.still_open(self._node(), self.route, bumps_only=self.trust_plan,
                               ahead=ahead):
            return True
        if not self.moved:
            self.dropped += 1
            if self.dropped >= self.cfg.sway_after and ahead is None:
                self.stats["near_checks_after"] = self.stats["actions"]
        return False

    def _approach(self, view, targets):
        if self._route_ok("approach") and self.target_cell is not None and targets[self.target_cell]:
            self.mode = "approach"
            return self._follow()
        probs = self._target_probs(view, targets)
        here = np.array(self._cell())
        for _ in range(4):
            if not targets.any():
                break
            idx = np.argwhere(targets)
            near = np.hypot(*(idx - here).T)
            best = tuple(int(v) for v in idx[np.lexsort((near, -probs[targets]))[0]])
            goals = (self.nav.navigable & ~self.bad_stands
                     & disk(self.cfg.grid, best, self.cfg.reach / self.cfg.cell))
            res = self.nav.route(self._node(), goals)
            if res is not None:
                self.target_cell, self.route, self.route_kind = best, res[0], "approach"
                self.moved = False
                if not self.route:
                    self._arrive()
                    return None
                self.mode = "approach"
                return self._follow()
            unreachable = disk(self.cfg.grid, best, 1)
            targets = targets & ~unreachable
            if self.search is None:
                self.suppress |= unreachable
        if self.search is not None:
            self._end_search()
            return None
        return self._explore(view)

    def _arrive(self) -> None:
        """At a stand: turn to the target cell, tilt to its type's horizon, then look around."""
        self.mode = "arrive"
        self.queue.extend(turn_actions(self.pose.yaw, facing_yaw(self._cell(), self.target_cell)))
        t = cat.CLASSES[self.search["cls"]] if self.search is not None else self.subgoals[self.k][1]
        base = interaction_horizon(t)
        self.looks = self._horizons(base, self.cfg.look_offsets)
        self._look_next()

    def _arrive_here(self) -> None:
        self.mode = "arrive"
        self.looks = self._horizons(self.pose.horizon, self.cfg.look_offsets[1:])

    def _horizons(self, base, offsets) -> list[int]:
        return [h for h in (base + o for o in offsets)
                if self.cfg.horizon_min <= h <= self.cfg.horizon_max]

    def _look_next(self) -> bool:
        """Queue the tilt to the next horizon to look at; False when none is left."""
        while self.looks:
            acts = navlib.look_actions(self.pose.horizon, self.looks.pop(0))
            if acts:
                self.queue.extend(acts)
                return True
        return False

    def _stand_failed(self) -> None:
        """The target could not be acted on from this cell (inspecting: was not seen from it)."""
        self.mode = ""
        if self._looking():
            self._end_search()
            return
        self.bad_stands[self._cell()] = True
        if self.target_cell is None:
            return
        self.stand_fails[self.target_cell] += 1
        if self.stand_fails[self.target_cell] >= self.cfg.stands_per_target:
            if self.search is not None:
                self._end_search()
            else:
                self.suppress |= disk(self.cfg.grid, self.target_cell, 1)
                self.target_cell = None

    def _explore(self, view):
        if self._route_ok("explore"):
            self.mode = "explore"
            return self._follow()
        if self.mode == "explore" and not self.route:      # a destination reached
            self.mode = self.route_kind = ""
            if self.cfg.explore_turns:
                self.queue.extend(navlib.look_actions(self.pose.horizon, self.cfg.scan_horizon))
                self.queue.extend([navlib.RIGHT] * self.cfg.explore_turns)
                return None
        if self.moved:                       # a route dropped before it moved is no destination
            self.explored += 1
            self.stats["destinations"] += 1
        if self.stats["destinations"] > self.cfg.give_up_after:
            self.done, self.ended_by = True, "give_up"
            return self._issue(STOP)
        if self._start_inspection(view):
            return None
        if self.explored > self.cfg.explore_budget and self._start_search(view):
            return None
        nav = self.nav.navigable
        far = ~disk(self.cfg.grid, self._cell(), self.cfg.explore_min / self.cfg.cell)
        unmapped = (view.top == 255) & ~self.nav.blocked
        for cand in (frontier(nav, view.top != 255) & far, nav & far, unmapped & far):
            idx = np.argwhere(cand)
            for i in self.rng.permutation(len(idx))[:6]:
                goal = np.zeros_like(cand)
                goal[tuple(idx[i])] = True
                res = self.nav.route(self._node(), goal)
                if res is not None and res[0]:
                    self.route, self.route_kind, self.mode = res[0], "explore", "explore"
                    self.moved = False
                    return self._follow()
        self.moved = True                    # nowhere to go: turn and look (a destination)
        return self._issue(navlib.RIGHT)

    # -- searching closed receptacles -------------------------------------------------------
    def _start_search(self, view) -> bool:
        g = self.subgoal()
        if g is None or g[1] not in cat.PICKUPABLE:     # only small things are put away
            return False
        cells = np.isin(view.top, SEARCHED) & ~self.searched
        if not cells.any():
            return False
        idx = np.argwhere(cells)
        best = tuple(int(v) for v in idx[np.argmin(np.hypot(*(idx - np.array(self._cell())).T))])
        self.search = {"cls": int(view.top[best]), "cell": best, "stage": "open"}
        self.target_cell, self.route, self.mode = None, [], ""
        self.stats["searches"] += 1
        return True

    def _start_inspection(self, view) -> bool:
        """Inspect the nearest unsearched mapped cell of the likeliest open receptacle type
        that holds the (unseen) target in ALFRED's train plans."""
        g = self.subgoal()
        if (g is None or self.inspected >= self.cfg.inspect_limit
                or self.explored < self.cfg.inspect_after or g[1] not in cat.PICKUPABLE):
            return False
        here = np.array(self._cell())
        for place, _ in likely_places(g[1]):
            cls = cat.CLASS_ID[place]
            cells = (view.top == cls) & ~self.searched
            if cls in SEARCHED or not cells.any():
                continue
            idx = np.argwhere(cells)
            best = tuple(int(v) for v in idx[np.argmin(np.hypot(*(idx - here).T))])
            self.search = {"cls": cls, "cell": best, "stage": "look"}
            self.target_cell, self.route, self.mode = None, [], ""
            self.inspected += 1
            self.stats["inspections"] += 1
            return True
        return False

    def _search_step(self, ok: bool) -> None:
        if not ok:
            self.stats["interaction_failures"] += 1
        if self.search["stage"] == "open" and ok:
            self.search["stage"] = "check"
        else:
            self._end_search()

    def _check_search(self, view) -> None:
        """After opening: the target inside ends the search, else the receptacle is closed."""
        cell = self.search["cell"]
        if self._mask(view, self.targets()) is not None:
            self.searched |= disk(self.cfg.grid, cell, 2)
            self.search, self.mode = None, ""
        else:
            self.search["stage"] = "close"
            self.mode, self.looks = "arrive", []

    def _end_search(self) -> None:
        """The search is over; an inspection leaves the count of destinations explored as it
        is (the closed receptacles wait for `explore_budget` more)."""
        looked = self._looking()
        if self.search is not None:
            self.searched |= disk(self.cfg.grid, self.search["cell"], 3 if looked else 2)
        self.search, self.target_cell = None, None
        self.mode, self.route = "", []
        if not looked:
            self.explored = 0


def _around(part: np.ndarray, other: np.ndarray) -> float:
    """The fraction of the 3-pixel ring around a mask component (holes in it included) that
    `other` covers: near 1 for a thing inside an open microwave, some for a bowl holding an
    apple, none for a thing elsewhere."""
    grown = cv2.dilate(part.astype(np.uint8), np.ones((7, 7), np.uint8)).astype(bool)
    ring = grown & ~part
    return float(other[ring].mean()) if ring.any() else 0.0

