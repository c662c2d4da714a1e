"""ALFRED's subgoal sequences, the expert's way of doing each task type.

`Subgoals` is mixed into `planner._Expert` (as `poses.PoseSearch` is): it reads the expert's
state (`state`, `frame`, `types`, `slice_of`, `basin_of`) and acts through its `step`, `go`,
`ensure_visible`, `instances`, `closed_ancestor`, `with_open`, `visible_px`, `near` and the
pose search's `find_pose` and `choose`. Each subgoal is ALFRED's interaction sequence:
  pickup           [Open container] Pickup [Close container]
  put              [Open receptacle] Put [Close receptacle]
  HeatObject       Open Microwave, Put, Close, ToggleOn, ToggleOff, Open, Pickup, Close
  CoolObject       Open Fridge, Put, Close, Open, Pickup, Close
  CleanObject      Put in SinkBasin, Faucet ToggleOn, ToggleOff, Pickup
  SliceObject      pick up a knife, Slice, put the knife down, pick up a slice
  look             pick up the object, go to the lamp, ToggleOn
and `TASKS` chains them for each of ALFRED's seven task types.
"""

from __future__ import annotations

import numpy as np

from escape_jax import categories as cat
from escape_jax.expert.poses import ExpertError

_TB = cat.type_tables()


class Subgoals:
    """What the expert does to pick up, put, heat, cool, clean and slice (see the module)."""

    # -- where the targets must be seen from ---------------------------------------------------
    def pickup_reqs(self, o):
        c = self.closed_ancestor(o)
        return [(c, self.state), (o, self.with_open(c))] if c >= 0 else [(o, self.state)]

    def put_reqs(self, r):
        c = self.closed_ancestor(r)          # a mug inside a closed cabinet
        if c >= 0:
            return [(c, self.state), (r, self.with_open(c))]
        if _TB["openable"][self.types[r]] and not bool(self.arr("obj_open")[r]):
            return [(r, self.state), (r, self.with_open(r))]
        return [(r, self.state)]

    def open_reqs(self, r):
        return [(r, self.state), (r, self.with_open(r))]

    # -- the sequences -----------------------------------------------------------------------
    def pickup(self, o, found=None):
        c = self.closed_ancestor(o)
        self.go(found or self.find_pose(self.pickup_reqs(o)))
        if c >= 0:
            self._within(c, o, lambda: self.step("PickupObject", o))
        else:
            self.step("PickupObject", o)

    def put(self, r, found=None):
        closed = bool(_TB["openable"][self.types[r]]) and not bool(self.arr("obj_open")[r])
        c = self.closed_ancestor(r)
        self.go(found or self.find_pose(self.put_reqs(r)))
        if c >= 0:
            def put_in():
                if closed:
                    self.step("OpenObject", r)
                    self.ensure_visible(r)
                self.step("PutObject", r)
                if closed:
                    self.step("CloseObject", r)
            self._within(c, r, put_in)
        elif closed:
            self.step("OpenObject", r)
            self.ensure_visible(r)
            self.step("PutObject", r)
            self.ensure_visible(r)
            self.step("CloseObject", r)
        else:
            self.step("PutObject", r)

    def _within(self, c, target, act):
        """Open the closed container `c`, `act` on `target` inside it, close `c` again."""
        self.step("OpenObject", c)
        self.ensure_visible(target)
        act()
        self.ensure_visible(c)
        self.step("CloseObject", c)

    def heat(self, o):
        def run_microwave(m):
            if bool(self.arr("obj_on")[m]):
                self.step("ToggleObjectOff", m)
            self.step("ToggleObjectOn", m)
            self.step("ToggleObjectOff", m)
        self._closed_in("Microwave", o, run_microwave)

    def cool(self, o):
        self._closed_in("Fridge", o)

    def _closed_in(self, kind, o, while_closed=None):
        """Put the held `o` into an openable of `kind` (as `choose` picks it), close it, run
        `while_closed` on it, open it, take `o` back out and close it again."""
        m, found = self.choose(self.instances(kind), self.open_reqs)
        self.go(found)
        if not bool(self.arr("obj_open")[m]):
            self.step("OpenObject", m)
        self.ensure_visible(m)
        self.step("PutObject", m)
        self.step("CloseObject", m)
        if while_closed is not None:
            while_closed(m)
        self.step("OpenObject", m)
        self.ensure_visible(o)
        self.step("PickupObject", o)
        self.ensure_visible(m)
        self.step("CloseObject", m)

    def clean(self, o):
        faucets = [f for f in self.instances("Faucet") if self.basin_of[f] >= 0]
        sinks = [f for f in faucets if cat.SIM_TYPES[self.types[self.basin_of[f]]] == "SinkBasin"]
        f, found = self.choose(sinks or faucets, lambda f: [(int(self.basin_of[f]), self.state),
                                                            (f, self.state)])
        b = int(self.basin_of[f])
        self.go(found)
        self.step("PutObject", b)
        self.ensure_visible(f)
        if bool(self.arr("obj_on")[f]):
            self.step("ToggleObjectOff", f)
        self.step("ToggleObjectOn", f)
        self.step("ToggleObjectOff", f)
        self.ensure_visible(o)
        self.step("PickupObject", o)

    def slice_and_pick(self, wholes):
        """Pick a knife, slice one of `wholes`, put the knife down, pick up a slice; returns it."""
        k, found = self.choose(self.instances("Knife") + self.instances("ButterKnife"),
                               self.pickup_reqs)
        self.pickup(k, found)
        whole, found = self.choose(wholes, self.pickup_reqs)
        c = self.closed_ancestor(whole)
        self.go(found)
        if c >= 0:
            self.step("OpenObject", c)
            self.ensure_visible(whole)
        self.step("SliceObject", whole)
        self.put(*self._knife_spot(k))
        slices = [int(s) for s in np.flatnonzero(self.slice_of == whole)
                  if bool(self.arr("obj_active")[s])]
        px = [self.visible_px(self.frame, s) for s in slices]
        if max(px, default=0) > 0 and self.near(self.state, slices[int(np.argmax(px))]):
            piece = slices[int(np.argmax(px))]
            self.step("PickupObject", piece)
        else:
            piece, found = self.choose(slices, self.pickup_reqs)
            self.pickup(piece, found)
        if c >= 0 and bool(self.arr("obj_open")[c]):    # an open door would block later views
            self.ensure_visible(c)
            self.step("CloseObject", c)
        return piece

    def _knife_spot(self, knife):
        """A receptacle to leave the knife on: one in view if possible, else the nearest."""
        kt = self.types[knife]
        ok = [int(i) for i in np.flatnonzero(_TB["can_contain"][self.types, kt]
                                             & self.arr("obj_active"))
              if not _TB["pickupable"][self.types[i]]
              and (not _TB["openable"][self.types[i]] or bool(self.arr("obj_open")[i]))]
        if not ok:
            raise ExpertError("nowhere to put the knife down")
        seen = [r for r in ok if self.visible_px(self.frame, r) > 0 and self.near(self.state, r)]
        if seen:
            return max(seen, key=lambda r: self.visible_px(self.frame, r)), None
        return self.choose(ok, self.put_reqs)

    def target(self, g: Goal, exclude=()):
        """Pick up (slicing first if needed) one instance of the task's object; return it."""
        if g.sliced:
            wholes = [o for o in self.instances(g.base_type) if not self.arr("obj_sliced")[o]]
            ready = [o for o in self.instances(g.object_type) if o not in exclude]
            if ready and not wholes:
                o, found = self.choose(ready, self.pickup_reqs)
                self.pickup(o, found)
                return o
            return self.slice_and_pick(wholes)
        o, found = self.choose([o for o in self.instances(g.object_type) if o not in exclude],
                               self.pickup_reqs)
        self.pickup(o, found)
        return o

    def parent_for(self, g: Goal, kind=None):
        """(receptacle, found pose) of the task's parent type that accepts type `kind`."""
        cands = self.instances(g.parent_type)
        if kind is not None:
            cands = [r for r in cands if _TB["can_contain"][self.types[r], kind]]
        return self.choose(cands, self.put_reqs)



# -- the task types ------------------------------------------------------------------------------
def _look_at_obj_in_light(ex, g) -> None:
    ex.target(g)
    lamp, found = ex.choose(ex.instances(g.toggle_type), lambda o: [(o, ex.state)])
    ex.go(found)
    if not bool(ex.arr("obj_on")[lamp]):
        ex.step("ToggleObjectOn", lamp)


def _pick_two_obj_and_place(ex, g) -> None:
    first = ex.target(g)
    r, found = ex.parent_for(g, ex.types[first])
    ex.put(r, found)
    ex.target(g, exclude=(first,))
    ex.put(r)


def _pick_and_place_with_movable_recep(ex, g) -> None:
    o = ex.target(g)
    m, found = ex.choose([m for m in ex.instances(g.mrecep_type)
                          if _TB["can_contain"][ex.types[m], ex.types[o]]], ex.put_reqs)
    ex.put(m, found)
    ex.pickup(m)
    ex.put(*ex.parent_for(g, ex.types[m]))


def _then_place(change=None):
    """Pick up the task's object, `change` it (heat, cool, clean; or nothing), put it in place."""
    def run(ex, g) -> None:
        o = ex.target(g)
        if change is not None:
            getattr(ex, change)(o)
        ex.put(*ex.parent_for(g, ex.types[o]))
    return run


TASKS = {
    "look_at_obj_in_light": _look_at_obj_in_light,
    "pick_two_obj_and_place": _pick_two_obj_and_place,
    "pick_and_place_with_movable_recep": _pick_and_place_with_movable_recep,
    "pick_and_place_simple": _then_place(),
    "pick_heat_then_place_in_recep": _then_place("heat"),
    "pick_cool_then_place_in_recep": _then_place("cool"),
    "pick_clean_then_place_in_recep": _then_place("clean"),
}
