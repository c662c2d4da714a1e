"""The host-facing environment: validation and friendly errors around the pure jitted step.

`Env` holds only the static config and its compiled functions. A step is
`(state, frame, action, mask) -> (state, frame, info)`: the frame is the current view, whose
instance image resolves the mask (as THOR does with its segmentation). `step_batch` runs many
episodes in lockstep with `vmap`.
"""

from __future__ import annotations

import dataclasses
import functools

import jax
import jax.numpy as jnp
import numpy as np

from escape_jax.config import SimConfig
from escape_jax.errors import UserError
from escape_jax.sim import actions as act
from escape_jax.sim.state import WorldState, cell_of


@dataclasses.dataclass(frozen=True)
class StepInfo:
    success: bool
    error: str      # "" on success
    done: bool
    t: int


def _pure_step(state, frame, action, mask, cfg):
    from escape_jax.sim.render import render_state

    new, ok, err = act.apply_action(state, action, mask, frame.instance, cfg)
    return new, render_state(new, cfg), ok, err


class Env:
    """ALFRED's action interface over the embedded simulator."""

    def __init__(self, cfg: SimConfig | None = None):
        from escape_jax.sim.render import render_state

        self.cfg = cfg or SimConfig()
        step = functools.partial(_pure_step, cfg=self.cfg)
        self._render = jax.jit(functools.partial(render_state, cfg=self.cfg))
        self._step = jax.jit(step)
        self._step_batch = jax.jit(jax.vmap(step))
        self._render_batch = jax.jit(jax.vmap(functools.partial(render_state, cfg=self.cfg)))

    @property
    def image_shape(self) -> tuple[int, int]:
        return (self.cfg.resolution, self.cfg.resolution)

    def check_pose(self, state: WorldState) -> None:
        """Raise a clear error if the agent's pose is not one ALFRED allows."""
        yaw, hor = int(state.yaw), int(state.horizon)
        if yaw % 90:
            raise UserError(f"yaw {yaw} is not a multiple of 90 degrees")
        if hor % 15 or not self.cfg.horizon_min <= hor <= self.cfg.horizon_max:
            raise UserError(f"horizon {hor} is not a multiple of 15 in "
                             f"[{self.cfg.horizon_min}, {self.cfg.horizon_max}]")
        ix, iz = np.asarray(cell_of(state.scene, state.agent_xz, self.cfg.cell))
        nav = np.asarray(state.scene.nav)
        if not (0 <= ix < nav.shape[0] and 0 <= iz < nav.shape[1] and nav[ix, iz]):
            x, z = np.asarray(state.agent_xz)
            raise UserError(f"agent position ({x:.2f}, {z:.2f}) is not a navigable cell")

    def reset(self, state: WorldState):
        """Validate a fresh episode state and render its first frame."""
        self.check_pose(state)
        return state, self._render(state)

    def render(self, state: WorldState):
        return self._render(state)

    def action_id(self, action: str | int) -> act.Action:
        """The table's row for ALFRED's name or an id."""
        if isinstance(action, str):
            if action not in act.ACTION_ID:
                raise UserError(f"unknown action {action!r}; known: {act.ACTIONS}")
            return act.ACTION_ID[action]
        if not 0 <= int(action) < len(act.Action):
            raise UserError(f"unknown action id {action}; 0..{len(act.Action) - 1}")
        return act.Action(int(action))

    def _mask(self, action: act.Action, mask) -> jax.Array:
        if mask is None:
            if action.interactive:
                raise UserError(f"{action.alfred} needs an interaction mask")
            return jnp.zeros(self.image_shape, bool)
        mask = jnp.asarray(mask)
        if mask.shape != self.image_shape:
            raise UserError(f"mask has shape {mask.shape}, expected {self.image_shape}")
        if mask.dtype != bool:
            raise UserError(f"mask must be boolean, got {mask.dtype}")
        return mask

    def step(self, state: WorldState, frame, action: str | int, mask=None):
        """One action. Bad input raises before anything changes; a failed action is ALFRED's."""
        a = self.action_id(action)
        m = self._mask(a, mask)
        new, new_frame, ok, err = self._step(state, frame, jnp.int32(a), m)
        info = StepInfo(success=bool(ok), error=act.Error(int(err)).message, done=bool(new.done),
                        t=int(new.t))
        return new, new_frame, info

    def step_batch(self, states: WorldState, frames, actions, masks):
        """B episodes in lockstep: arrays in, arrays out (success, error ids) with no host trip."""
        return self._step_batch(states, frames, jnp.asarray(actions, jnp.int32), jnp.asarray(masks))

    def render_batch(self, states: WorldState):
        return self._render_batch(states)
