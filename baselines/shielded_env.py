"""The PettingZoo env with the safety shield in the loop, for training shielded policies.

``ShieldedParallelEnv(env)`` is a ``ParallelEnv`` over a :class:`RoundaboutParallelEnv`
whose ``step(actions)`` passes on, instead of each agent's action, the action of
:class:`planners.shield.SafetyShield` (the action itself when it passes the MCTS's
expansion check, else the nearest safe one, else the least risky one; joint over the CAVs
in slot order), and reports in ``infos[agent]["shield_intervened"]`` whether the agent's
action was replaced in that step (``False`` after ``reset`` and for agents that appear).
Everything else (spaces, agents, observations, rewards, ``snapshot()``) is the wrapped
env's. A learner thus sees the consequences of the shielded action for its own proposal.
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

from planners.shield import SafetyShield, ShieldConfig
from roundabout_env.env import RoundaboutParallelEnv, Snapshot
from roundabout_env.state import WorldState

INFO_KEY = "shield_intervened"
"""``infos[agent]`` entry: whether the shield replaced the agent's action in the step."""


class ShieldedParallelEnv(ParallelEnv):
    """A :class:`RoundaboutParallelEnv` whose actions go through the safety shield.

    Args:
        env: the env to wrap.
        shield_config: shield parameters (defaults when ``None``).
    """

    metadata: ClassVar[dict[str, Any]] = {**RoundaboutParallelEnv.metadata,
                                          "name": "roundabout_shielded_v0"}

    def __init__(self, env: RoundaboutParallelEnv,
                 shield_config: ShieldConfig | None = None) -> None:
        self.env = env
        self.shield = SafetyShield(shield_config)
        self.possible_agents = list(env.possible_agents)
        self.render_mode = env.render_mode
        self.last_interventions: frozenset[str] = frozenset()
        """The agents whose action the last ``step`` replaced."""

    @property
    def agents(self) -> list[str]:
        """The live agents of the wrapped env."""
        return self.env.agents

    @property
    def unwrapped(self) -> RoundaboutParallelEnv:
        """The wrapped env."""
        return self.env

    def observation_space(self, agent: str) -> spaces.Space:
        """The wrapped env's observation space of ``agent``."""
        return self.env.observation_space(agent)

    def action_space(self, agent: str) -> spaces.Space:
        """The wrapped env's action space of ``agent``."""
        return self.env.action_space(agent)

    def reset(self, seed: int | None = None, options: dict | None = None
              ) -> tuple[dict[str, np.ndarray], dict[str, dict[str, Any]]]:
        """Reset the wrapped env; every agent's ``shield_intervened`` is ``False``."""
        obs, infos = self.env.reset(seed=seed, options=options)
        self.last_interventions = frozenset()
        for info in infos.values():
            info[INFO_KEY] = False
        return obs, infos

    def step(self, actions: dict[str, Any]) -> tuple[dict, dict, dict, dict, dict]:
        """Step the wrapped env with the shielded ``actions`` (module docstring).

        Raises:
            ValueError: as the wrapped env's ``step`` (a missing action, one for an agent
                that is not live, or one outside the action space); the world is unchanged.
            KeyError: an unknown agent id.
        """
        if set(actions) != set(self.env.agents):
            return self.env.step(actions)  # the env raises, naming what is wrong
        outcome = self.shield.filter(actions, self.env.snapshot())
        obs, rewards, terminations, truncations, infos = self.env.step(outcome.actions)
        self.last_interventions = outcome.intervened
        for agent, info in infos.items():
            info[INFO_KEY] = agent in outcome.intervened
        return obs, rewards, terminations, truncations, infos

    def snapshot(self) -> Snapshot:
        """The wrapped env's ``snapshot()``."""
        return self.env.snapshot()

    @property
    def world(self) -> WorldState:
        """The wrapped env's current world state (do not modify)."""
        return self.env.world

    def state(self) -> np.ndarray:
        """The wrapped env's global state."""
        return self.env.state()

    def render(self) -> np.ndarray | None:
        """The wrapped env's ``render()``."""
        return self.env.render()

    def close(self) -> None:
        """Close the wrapped env."""
        self.env.close()


def shielded_parallel_env(scenario: str = "case2", *, action_type: str = "discrete",
                          render_mode: str | None = None,
                          shield_config: ShieldConfig | None = None,
                          **overrides: Any) -> ShieldedParallelEnv:
    """``roundabout_env.parallel_env(scenario, ...)`` behind the shield."""
    return ShieldedParallelEnv(RoundaboutParallelEnv(scenario, action_type=action_type,
                                                     render_mode=render_mode, **overrides),
                               shield_config)
