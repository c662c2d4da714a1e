"""The ESCAPE agent: an instruction in, actions out, seeing through one perception source.

    agent = Agent(perception.load("oracle", sim_cfg))
    agent.reset(goal="Put a washed apple in the fridge.", steps=[...])
    state, frame = env.reset(start_state)
    ok = True
    while not bool(state.done):
        action, mask = agent.act(frame, ok, world=state)   # world: read by `oracle` only
        state, frame, info = env.step(state, frame, action, mask)
        ok = info.success

`reset` turns the instruction into subgoals (the shipped parser and the templates, or the
episode's own ALFRED parameters with `pddl=`); `act` integrates the last success flag, maps the
frame at the agent's own pose and lets the policy choose. The batched evaluator
(`eval.episodes`) drives many agents at once through the same `observe / wants / decide`
calls with one batched perception step.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from escape_jax.agent.perception import Perception
from escape_jax.agent.policy import Policy, PolicyConfig
from escape_jax.agent.pose import START_HORIZON
from escape_jax.language.templates import expand_params


def subgoals_for(goal: str = "", steps=None, task_type: str = "", pddl: dict | None = None,
                 parser_dir=None):
    """(subgoals, parse or None, task type): from ALFRED parameters when `pddl` is given,
    else from the parser on the goal (and the step-by-step instructions, if any)."""
    if pddl is not None:
        return expand_params(task_type, pddl), None, task_type
    from escape_jax.language.api import parse

    p = parse(goal, steps, parser_dir=parser_dir)
    return p.subgoals, p, p.task_type


class Agent:
    """One episode at a time; `act` runs its perception on a batch of one."""

    def __init__(self, perception: Perception, cfg: PolicyConfig | None = None, seed: int = 0):
        self.perception = perception
        self.cfg = cfg or PolicyConfig(grid=perception.grid, cell=perception.cell)
        self.seed = seed
        self.policy: Policy | None = None
        self.parse = None

    def reset(self, goal: str = "", steps=None, *, task_type: str = "", pddl: dict | None = None,
              subgoals=None, start_horizon: int = START_HORIZON, seed: int | None = None,
              parser_dir=None) -> None:
        """Start an episode from an instruction (or ALFRED parameters, or ready subgoals)."""
        if subgoals is None:
            subgoals, self.parse, task_type = subgoals_for(goal, steps, task_type, pddl,
                                                           parser_dir)
        self.start(subgoals, task_type, start_horizon, self.seed if seed is None else seed)

    def start(self, subgoals, task_type: str, start_horizon: int, seed: int) -> None:
        """Start an episode from ready subgoals (what `reset` and the batched driver call)."""
        self.policy = Policy(subgoals, self.cfg, seed, task_type, start_horizon)
        self._state = None

    # the three calls a batched driver makes, in this order, once per step
    def observe(self, last_ok: bool) -> None:
        self.policy.observe(last_ok)

    def wants(self):
        return self.policy.wants()

    def decide(self, view):
        return self.policy.decide(view)

    def act(self, frame, last_ok: bool = True, world=None):
        """(action name, bool mask or None) for the current frame."""
        if self.policy is None:
            raise RuntimeError("call reset() before act()")
        self.observe(last_ok)
        if self._state is None:
            self._state = self.perception.init(1)
        classes = np.asarray([self.wants()], np.int32)
        batch = lambda x: jax.tree.map(lambda a: jnp.asarray(a)[None], x)  # noqa: E731
        self._state, view = self.perception.step(
            self._state, batch(frame), self.policy.pose_array()[None], np.array([last_ok]),
            classes, None if world is None else batch(world))
        return self.decide(view.lane(0))
