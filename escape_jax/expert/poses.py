"""Where the expert stands: the cheapest pose from which its targets are in view.

Walking is BFS over poses (`nav.py`) at the walking horizon; a pose's cost adds the horizon
and bearing off the target's centre (`CENTRE_WEIGHT`) and its distance from the target
(`NEAR_WEIGHT`), as ALFRED's expert stands. Geometry (`viewpoints.pose_views`) ranks the poses,
renders confirm them, cheapest first, over passes that relax the margin, the line of sight,
the pixel count and the reach in turn.
"""

from __future__ import annotations

import functools

import jax
import numpy as np

from escape_jax import categories as cat
from escape_jax.expert import nav as navlib
from escape_jax.sim.viewpoints import YAWS, pose_views

RENDER_CHECKS = 24          # confirmed-by-render candidates tried per pass of a pose search


@functools.partial(jax.jit, static_argnums=3)
def _distances(state, o, xz, camera_height):
    """f32[N]: the simulator's `object_distance` of object `o` from each agent position."""
    from escape_jax.sim.actions import object_distance
    return jax.vmap(lambda p: object_distance(state.replace(agent_xz=p), o, camera_height))(xz)


class ExpertError(RuntimeError):
    """The expert found no way to do a subgoal (an unreachable or invisible target)."""


class PoseSearch:
    """The pose search of `planner._Expert`, which it is mixed into: it reads the expert's
    scene arrays and settings (cells, xz, nav, hs, types, floor_y, shell, min_px, reach,
    walk_horizon, centre_weight, near_weight, prefer, cfg, env, state) and its `pose`, `box`,
    `visible_px` and `near`."""

    def occluders(self, state, exclude):
        """Boxes shown in `state` (shell and the `exclude` objects left out), for line of sight."""
        from escape_jax.sim.state import primitives
        pr = primitives(state)
        owner = np.asarray(pr.obj)
        keep = np.asarray(pr.shown) & ~np.isin(owner, list(exclude)) & ~np.isin(
            self.types[owner], self.shell)
        return np.asarray(pr.lo)[keep], np.asarray(pr.hi)[keep]

    def _ancestors(self, state, o):
        out, p = [o], int(state.obj_parent[o])
        for _ in range(3):
            if p < 0:
                break
            out.append(p)
            p = int(state.obj_parent[p])
        return out

    def near_cells(self, state, o):
        """bool[N]: cells from which the simulator's distance rule lets the agent act on `o`."""
        import jax.numpy as jnp
        d = _distances(state, jnp.int32(o), jnp.asarray(self.xz, jnp.float32),
                       self.cfg.camera_height)
        return np.asarray(d) <= self.cfg.visibility_distance

    def _views(self, reqs, margin, occlude, close):
        ok = np.ones((len(self.cells), 4, len(self.hs)), bool)
        for o, st in reqs:
            lo, hi = self.box(st, o)
            occ = self.occluders(st, self._ancestors(st, o)) if occlude else None
            ok &= pose_views(self.xz, lo, hi, self.cfg, floor_y=self.floor_y, margin=margin,
                             occluders=occ, near=self.near_cells(st, o))
            if close:
                c = (lo + hi) / 2
                flat = np.hypot(self.xz[:, 0] - c[0], self.xz[:, 1] - c[2])
                ok &= (flat <= self.reach)[:, None, None]
        return ok

    def _costs(self, reqs=()):
        """(f64[N,4,H] steps to each pose, the BFS distances): walking happens at WALK_HORIZON
        (ALFRED's expert looks down to 45 to move and then to the target), a horizon off the one that
        centres the last target costs CENTRE_WEIGHT per 15 degrees, and standing away from it
        NEAR_WEIGHT per 0.25 m."""
        ix, iz, r, h0 = self.pose()
        dist = navlib.bfs(self.nav, (ix, iz, r))
        d = dist[self.cells[:, 0], self.cells[:, 1], :].astype(np.float64)     # [N,4]
        d[d < 0] = np.inf
        look_here = np.abs(self.hs - h0) / 15.0
        if self.walk_horizon is None:
            walk_look = look_here
        else:
            walk_look = (abs(h0 - self.walk_horizon) + np.abs(self.hs - self.walk_horizon)) / 15.0
        cost = np.where((d == 0)[:, :, None], look_here[None, None, :],
                        d[:, :, None] + walk_look[None, None, :])
        if not reqs:
            return cost, dist
        o, st = reqs[-1]
        lo, hi = self.box(st, o)
        c = (lo + hi) / 2
        flat = np.hypot(self.xz[:, 0] - c[0], self.xz[:, 1] - c[2])     # [N] to the target
        if self.centre_weight:
            down = np.degrees(np.arctan2(self.floor_y + self.cfg.camera_height - c[1], flat))
            tilt = np.abs(self.hs[None, :] - down[:, None])[:, None, :]              # [N,1,H]
            cost = cost + self.centre_weight * tilt / 15.0
            # and facing it: the bearing off the view axis, per 15 degrees
            bearing = np.degrees(np.arctan2(c[0] - self.xz[:, 0], c[2] - self.xz[:, 1]))
            off = np.abs((bearing[:, None] - YAWS[None, :] + 180) % 360 - 180)      # [N,4]
            cost = cost + self.centre_weight * off[:, :, None] / 15.0
        if self.near_weight:
            # poses near the target win whatever the route to them (ALFRED's expert walks to a
            # viewpoint chosen per object, not per start)
            cost = cost + self.near_weight * (flat / self.cfg.cell)[:, None, None]
        return cost, dist

    # (sample margin, line of sight, strict pixel count, within reach), most wanted first
    PASSES = ((0.85, True, True, True), (1.0, True, True, True), (0.85, True, True, False),
              (1.0, False, True, False), (1.0, False, False, False))

    def find_pose(self, reqs):
        """Cheapest (ix, iz, r, horizon) from which every (object, state) in `reqs` is seen,
        preferring poses within `reach` of the targets (as ALFRED's expert stands).

        Geometry ranks the poses; renders confirm them (the converted scenes are approximate),
        cheapest first.
        """
        cost, dist = self._costs(reqs)
        tried = set()
        for margin, occlude, strict, close in self.PASSES:
            c = np.where(self._views(reqs, margin, occlude, close), cost, np.inf).ravel()
            order = np.argsort(c, kind="stable")
            checks = 0
            for flat in order:
                if not np.isfinite(c[flat]) or checks >= RENDER_CHECKS:
                    break
                if (flat, strict) in tried:
                    continue
                tried.add((flat, strict))
                checks += 1
                n, k, hh = np.unravel_index(flat, cost.shape)
                if self._confirm(reqs, self.xz[n], int(YAWS[k]), int(self.hs[hh]), strict):
                    return (int(self.cells[n, 0]), int(self.cells[n, 1]), int(k),
                            int(self.hs[hh])), dist
        names = [cat.SIM_TYPES[self.types[o]] for o, _ in reqs]
        raise ExpertError(f"no reachable pose sees {names}")

    def _confirm(self, reqs, xz, yaw, hor, strict):
        import jax.numpy as jnp
        for o, st in reqs:
            s = st.replace(agent_xz=jnp.asarray(xz, jnp.float32), yaw=jnp.int32(yaw),
                           horizon=jnp.int32(hor))
            px = self.visible_px(self.env.render(s), o)
            if px < (self.min_px if strict else 1) or not self.near(s, o):
                return False
        return True

    def est_cost(self, reqs, cost):
        """Cheap geometric estimate (no render) of the steps to see `reqs`; inf if never."""
        for margin, occlude, _, close in self.PASSES[::2]:
            c = np.min(np.where(self._views(reqs, margin, occlude, close), cost, np.inf))
            if np.isfinite(c):
                return float(c)
        return np.inf

    def choose(self, cands, reqs_fn):
        """(instance, found pose): the cheapest-looking candidate whose pose a render confirms
        (the `prefer`red instances first, cheapest first among them)."""
        if not cands:
            raise ExpertError("no candidate instance")
        cost, _ = self._costs()
        est = [self.est_cost(reqs_fn(o), cost) for o in cands]
        rank = [(o not in self.prefer, e) for o, e in zip(cands, est)]
        last = None
        for i in sorted(range(len(cands)), key=rank.__getitem__):
            try:
                return cands[i], self.find_pose(reqs_fn(cands[i]))
            except ExpertError as e:
                last = e
        raise last
