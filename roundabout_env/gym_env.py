"""Single-agent Gymnasium env ``roundabout_env/Roundabout-v0`` over the parallel env.

One CAV (``cav_0``) among HDVs by default (the ``single`` preset: 1 CAV, 4 HDVs); any
scenario with exactly one CAV works. Spaces, rewards and infos are those of
:class:`~roundabout_env.env.RoundaboutParallelEnv` for that agent.
"""

from __future__ import annotations

from typing import Any, ClassVar

import gymnasium as gym
import numpy as np

from roundabout_env.env import RoundaboutParallelEnv


class RoundaboutGymEnv(gym.Env):
    """Gymnasium view of a one-CAV roundabout."""

    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["human", "rgb_array"], "render_fps": 5}

    def __init__(self, scenario: str = "single", *, action_type: str = "discrete",
                 render_mode: str | None = None, **overrides: Any) -> None:
        """Create the env; arguments as for :func:`roundabout_env.parallel_env`.

        Raises:
            ValueError: if the scenario does not have exactly one CAV.
        """
        self._env = RoundaboutParallelEnv(scenario, action_type=action_type,
                                          render_mode=render_mode, **overrides)
        if len(self._env.possible_agents) != 1:
            raise ValueError(f"Roundabout-v0 needs exactly one CAV, scenario {scenario!r} has "
                             f"{len(self._env.possible_agents)}; set n_cav=1")
        self._agent = self._env.possible_agents[0]
        self.observation_space = self._env.observation_space(self._agent)
        self.action_space = self._env.action_space(self._agent)
        self.render_mode = render_mode

    @property
    def parallel(self) -> RoundaboutParallelEnv:
        """The wrapped parallel env (for ``snapshot()`` and the world state)."""
        return self._env

    def reset(self, *, seed: int | None = None, options: dict | None = None
              ) -> tuple[np.ndarray, dict[str, Any]]:
        """Start an episode."""
        super().reset(seed=seed)
        obs, infos = self._env.reset(seed=seed, options=options)
        return obs[self._agent], infos[self._agent]

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """One step of the CAV."""
        obs, rew, term, trunc, infos = self._env.step({self._agent: action})
        return (obs[self._agent], rew[self._agent], term[self._agent], trunc[self._agent],
                infos[self._agent])

    def render(self) -> np.ndarray | None:
        """Render as the parallel env does."""
        return self._env.render()

    def close(self) -> None:
        """Close the renderer."""
        self._env.close()
