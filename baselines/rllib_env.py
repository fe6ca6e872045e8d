"""The roundabout as an RLlib ``MultiAgentEnv``, through RLlib's PettingZoo wrapper.

:class:`RoundaboutRllibEnv` is RLlib's ``ParallelPettingZooEnv`` over
:class:`~roundabout_env.env.RoundaboutParallelEnv` with three additions the wrapper lacks:

- its spaces cover every possible agent, not only those live at the first reset (in
  ``demand`` CAVs enter later);
- ``agents`` follows the live agents after every reset and step;
- a scenario mix: one PettingZoo env per scenario, used in turn, episode after episode: the
  turns start at scenario ``w mod len(scenarios)`` when the env of RLlib env runner ``w`` is
  built and move on at every reset (RLlib's env check, which resets the env before the
  runner's first seeded reset, included; it does so the same way in every run).

Seeding: ``reset(seed=s)`` (RLlib passes ``config.seed`` + the env runner's index at the first
reset) seeds scenario ``j``'s env with ``SeedSequence([s, j])`` when it is next used; later
resets without a seed continue each env's own generators, as the PettingZoo env does.

Needs ``ray[rllib]`` (the ``rllib`` extra).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from ray.rllib.env.wrappers.pettingzoo_env import ParallelPettingZooEnv

from baselines.rl_train import check_cav_scenarios
from roundabout_env.env import RoundaboutParallelEnv


class RoundaboutRllibEnv(ParallelPettingZooEnv):
    """The PettingZoo env of each scenario in turn, as one RLlib ``MultiAgentEnv``.

    Args:
        env_config: RLlib's env config (an ``EnvContext``, or a plain dict): ``scenarios``
            (preset names with CAVs, default ``("case1", "case2")``), ``overrides`` (flat
            config overrides of every world, e.g. the training reward) and, from an
            ``EnvContext``, ``worker_index``.

    Raises:
        ValueError: an unknown or CAV-free scenario, or scenarios whose CAV sets differ
            (one policy needs one set of agent ids per env).
    """

    def __init__(self, env_config: dict[str, Any] | None = None) -> None:
        config = dict(env_config or {})
        scenarios: Sequence[str] = tuple(config.get("scenarios", ("case1", "case2")))
        overrides: dict[str, Any] = dict(config.get("overrides", {}))
        if not scenarios:
            raise ValueError("env_config['scenarios'] is empty; expected preset names")
        check_cav_scenarios(scenarios, "env_config['scenarios']")
        self.envs = [RoundaboutParallelEnv(name, **overrides) for name in scenarios]
        self.scenarios = tuple(scenarios)
        agent_sets = {tuple(env.possible_agents) for env in self.envs}
        if len(agent_sets) > 1:
            raise ValueError(f"scenarios {self.scenarios} have different CAV sets "
                             f"{sorted(agent_sets)}; train them in separate runs")
        self._next = int(getattr(env_config, "worker_index", 0)) % len(self.envs)
        self._seeds: list[int | None] = [None] * len(self.envs)
        super().__init__(self.envs[self._next])
        first = self.envs[0]
        self.possible_agents = list(first.possible_agents)
        self._agent_ids = set(self.possible_agents)
        self.observation_space = gym.spaces.Dict(
            {a: first.observation_space(a) for a in self.possible_agents})
        self.action_space = gym.spaces.Dict(
            {a: first.action_space(a) for a in self.possible_agents})
        self.agents = []

    @property
    def scenario(self) -> str:
        """The scenario of the current episode."""
        return self.scenarios[self.envs.index(self.par_env)]

    def reset(self, *, seed: int | None = None, options: dict | None = None
              ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        """Start the next episode, in the next scenario of the mix."""
        if seed is not None:
            self._seeds = [int(np.random.SeedSequence([seed, j]).generate_state(1)[0])
                           for j in range(len(self.envs))]
        j = self._next
        self._next = (j + 1) % len(self.envs)
        self.par_env = self.envs[j]
        env_seed, self._seeds[j] = self._seeds[j], None
        obs, infos = self.par_env.reset(seed=env_seed, options=options)
        self.agents = list(self.par_env.agents)
        return obs, infos

    def step(self, action_dict: dict[str, Any]) -> tuple[dict, dict, dict, dict, dict]:
        """One step of the current episode (``"__all__"`` as RLlib's wrapper sets it)."""
        out = super().step(action_dict)
        self.agents = list(self.par_env.agents)
        return out
