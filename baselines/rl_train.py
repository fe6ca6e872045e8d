"""Training of the shared-policy RL baselines (PPO with action masks, SAC) on the VecEnv.

This is the one code path of ``scripts/train_rl.py`` and of the smoke tests: a
:class:`TrainConfig`, :func:`make_vec_env` (the scenario mix as a
:class:`~baselines.vec_env.RoundaboutVecEnv`), :func:`make_model` and :func:`train`, with
callbacks for a tqdm progress bar, periodic evaluation on held-out seeds through
:func:`roundabout_env.episode.run_episode` (the safety metrics of
:func:`roundabout_env.aggregate.aggregate`, logged to TensorBoard and appended to
``evaluations.jsonl``) and checkpoints.

Reward: the worlds use ``reward_model="interim"`` by default (progress, speed tracking,
collision / off-road penalties and the exit bonus of :func:`rewards.interim_rewards`) with
the training weights :data:`REWARD_TERMS` and penalties :data:`DEFAULT_PENALTY`. With the
interim defaults (progress weight 1, exit bonus 5) PPO learns to drive extra laps of the
ring: odometer progress at up to 10 m/s pays more than leaving, and Case 1 CAVs were
still circling at the time limit after 2M steps. With progress worth 0.05 per
``v_des * dt`` and an exit bonus of 50, a lap pays less than the exit. ``reward_model="paper"``
trains on the paper's Shapley-credited reward instead, at about a third of the env speed
(it runs ``safety.assess`` every step).
"""

from __future__ import annotations

import json
import sys
import time
from collections.abc import Iterable
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
import torch
from sb3_contrib import MaskablePPO
from stable_baselines3 import SAC
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import BaseCallback, CallbackList, CheckpointCallback
from stable_baselines3.common.utils import set_random_seed
from tqdm import tqdm

from baselines.rl import ALGOS, SB3Policy, load_model
from baselines.vec_env import RoundaboutVecEnv
from planners.base import Planner
from roundabout_env.aggregate import aggregate
from roundabout_env.episode import episode_seed, run_episode
from roundabout_env.scenarios import PRESETS

ACTION_TYPE = {"ppo": "discrete", "sac": "continuous"}
DEFAULT_PENALTY = 200.0
"""Collision and off-road penalty of the training reward (interim default: 10)."""
REWARD_TERMS = {"progress_weight": 0.05, "speed_weight": 1.0, "exit_bonus": 50.0}
"""Interim reward weights of the training worlds (interim defaults: 1.0, 0.2, 5.0)."""
EVAL_SEED_OFFSET = 1_000_003
"""Evaluation episodes use ``episode_seed(seed + EVAL_SEED_OFFSET, i)``: held out from
training (whose worlds are seeded ``SeedSequence([seed, world, episode])``) and from
``scripts/simulate.py --seed 0``."""


@dataclass(frozen=True)
class TrainConfig:
    """One training run.

    Attributes:
        algo: ``"ppo"`` (MaskablePPO, discrete actions) or ``"sac"`` (continuous actions).
        mix: scenario preset -> number of worlds in the batch (e.g. ``{"case1": 8,
            "case2": 8}``); ``penetration`` worlds take ``n_cav`` / ``n_hdv`` from
            ``overrides``.
        seed: seeds the worlds, the network initialisation and the sampling.
        total_steps: SB3 timesteps (slot steps, idle slots included) to train for.
        reward_model: the worlds' ``reward_model`` (``"interim"`` or ``"paper"``).
        penalty: collision and off-road penalty of the interim reward [-].
        overrides: further flat config overrides for every world (over
            :data:`REWARD_TERMS` with the interim reward).
        eval_every: SB3 timesteps between evaluations (0: none).
        eval_episodes: held-out episodes per evaluation scenario.
        eval_scenarios: scenarios evaluated.
        checkpoint_every: SB3 timesteps between checkpoints (0: none).
        hyper: algorithm keyword arguments over the defaults of :func:`make_model`.
        init: a saved model of the same algorithm whose policy (and value) network starts
            the training (fine-tuning, e.g. PPO from the MCTS-distilled policy); its
            ``policy_kwargs`` (layer widths, activation) replace those of ``hyper``.
            ``None``: a fresh network.
    """

    algo: str = "ppo"
    mix: dict[str, int] = field(default_factory=lambda: {"case1": 8, "case2": 8})
    seed: int = 0
    total_steps: int = 2_000_000
    reward_model: str = "interim"
    penalty: float = DEFAULT_PENALTY
    overrides: dict[str, Any] = field(default_factory=dict)
    eval_every: int = 200_000
    eval_episodes: int = 20
    eval_scenarios: tuple[str, ...] = ("case1", "case2")
    checkpoint_every: int = 500_000
    hyper: dict[str, Any] = field(default_factory=dict)
    init: str | None = None

    def __post_init__(self) -> None:
        if self.algo not in ALGOS:
            raise ValueError(f"unknown algo {self.algo!r}; expected one of {ALGOS}")
        check_cav_scenarios(self.mix, "mix")
        for name, count in self.mix.items():
            if not isinstance(count, int) or count < 1:
                raise ValueError(f"mix[{name!r}] = {count!r}; expected a positive int")
        if self.init is not None and not Path(self.init).exists():
            raise ValueError(f"init: model file {self.init} does not exist")
        if self.total_steps < 1:
            raise ValueError(f"total_steps = {self.total_steps}; expected >= 1")

    @property
    def scenarios(self) -> list[str]:
        """One preset name per world, in mix order."""
        return [name for name, count in self.mix.items() for _ in range(count)]

    @property
    def world_overrides(self) -> dict[str, Any]:
        """Config overrides of every training world."""
        terms = REWARD_TERMS if self.reward_model == "interim" else {}
        return {"reward_model": self.reward_model, **terms, "collision_penalty": self.penalty,
                "offroad_penalty": self.penalty, **self.overrides}


def check_cav_scenarios(names: Iterable[str], field: str) -> None:
    """Raise unless every name is a scenario preset with CAVs (a policy needs agents).

    Args:
        names: scenario preset names.
        field: the config field being checked, for the message.

    Raises:
        ValueError: an unknown name, or ``hdv_only``.
    """
    for name in names:
        if name not in PRESETS or name == "hdv_only":
            raise ValueError(f"{field}: unknown or CAV-free scenario {name!r}; expected "
                             f"presets with CAVs from {sorted(PRESETS)}")


def make_vec_env(config: TrainConfig) -> RoundaboutVecEnv:
    """The training batch of ``config``."""
    return RoundaboutVecEnv(config.scenarios, seed=config.seed,
                            action_type=ACTION_TYPE[config.algo],
                            overrides=config.world_overrides)


def make_model(config: TrainConfig, env: RoundaboutVecEnv, log_dir: Path | None
               ) -> BaseAlgorithm:
    """A fresh model of ``config.algo`` on ``env`` (defaults overridden by ``config.hyper``)."""
    tb = str(log_dir / "tb") if log_dir is not None else None
    if config.algo == "ppo":
        kw: dict[str, Any] = {"n_steps": 256, "batch_size": 2048, "n_epochs": 5,
                              "learning_rate": 3e-4, "gamma": 0.99, "gae_lambda": 0.95,
                              "ent_coef": 0.01, "clip_range": 0.2,
                              "policy_kwargs": {"net_arch": [128, 128]}}
        kw.update(config.hyper)
        return MaskablePPO("MlpPolicy", env, seed=config.seed, tensorboard_log=tb,
                           device="cpu", verbose=0, **kw)
    kw = {"learning_rate": 3e-4, "buffer_size": 300_000, "batch_size": 256, "gamma": 0.99,
          "train_freq": 1, "gradient_steps": 4, "learning_starts": 5_000,
          "policy_kwargs": {"net_arch": [128, 128]}}
    kw.update(config.hyper)
    return SAC("MlpPolicy", env, seed=config.seed, tensorboard_log=tb, device="cpu", verbose=0,
               **kw)


def evaluate(model: BaseAlgorithm, config: TrainConfig, episodes: int) -> dict[str, Any]:
    """Deterministic policy on ``episodes`` held-out seeds per evaluation scenario.

    Returns:
        ``{scenario: aggregate(...) figures}``.
    """
    return run_policy(SB3Policy(model, name=config.algo), config.eval_scenarios,
                      config.seed + EVAL_SEED_OFFSET, episodes, ACTION_TYPE[config.algo])


def run_policy(policy: Planner, scenarios: tuple[str, ...] | list[str], seed: int,
               episodes: int, action_type: str = "discrete") -> dict[str, Any]:
    """``policy`` on episodes ``episode_seed(seed, 0 .. episodes - 1)`` of every scenario.

    Returns:
        ``{scenario: aggregate(...) figures}``.
    """
    return {scenario: aggregate([
        run_episode(scenario, policy, episode_seed(seed, i), action_type=action_type).metrics
        for i in range(episodes)]) for scenario in scenarios}


class _Progress(BaseCallback):
    """tqdm bar over the timesteps, with the mean episode return of the last 100 agents."""

    def __init__(self, total: int) -> None:
        super().__init__()
        self._total = total
        self._bar: tqdm | None = None

    def _on_training_start(self) -> None:
        self._bar = tqdm(total=self._total, initial=self.num_timesteps, unit="step",
                         desc="train", file=sys.stderr, smoothing=0.05)

    def _on_step(self) -> bool:
        assert self._bar is not None
        self._bar.update(self.num_timesteps - self._bar.n)
        buf = self.model.ep_info_buffer
        if buf and self.n_calls % 50 == 0:
            self._bar.set_postfix(ep_return=f"{np.mean([e['r'] for e in buf]):.1f}")
        return True

    def _on_training_end(self) -> None:
        if self._bar is not None:
            self._bar.close()


class _Evaluate(BaseCallback):
    """Held-out evaluation every ``every`` timesteps, logged and appended to a JSONL file."""

    def __init__(self, config: TrainConfig, out: Path | None) -> None:
        super().__init__()
        self._config = config
        self._out = out
        self._next = config.eval_every

    def _on_step(self) -> bool:
        if self._config.eval_every <= 0 or self.num_timesteps < self._next:
            return True
        self._next += self._config.eval_every
        self.record_now()
        return True

    def record_now(self) -> None:
        """Evaluate now and write the figures."""
        start = time.perf_counter()
        figures = evaluate(self.model, self._config, self._config.eval_episodes)
        buf = self.model.ep_info_buffer
        row = {"timesteps": int(self.num_timesteps),
               "train_ep_return": float(np.mean([e["r"] for e in buf])) if buf else None,
               "eval_s": round(time.perf_counter() - start, 2), **figures}
        for scenario, fig in figures.items():
            for key in ("collision_rate", "cav_exit_share", "pet_violation_rate", "avg_speed"):
                if fig[key] is not None:
                    self.logger.record(f"eval/{scenario}/{key}", fig[key])
        self.logger.dump(self.num_timesteps)
        if self._out is not None:
            with self._out.open("a") as fh:
                fh.write(json.dumps(row) + "\n")


def train(config: TrainConfig, out_dir: Path | None, *, resume: Path | None = None,
          progress: bool = True) -> BaseAlgorithm:
    """Train (or resume) a model.

    Writes ``model.zip``, ``model.json``, TensorBoard logs, ``evaluations.jsonl`` and
    checkpoints under ``out_dir`` (nothing when ``None``).

    Args:
        config: the run.
        out_dir: output directory.
        resume: a checkpoint to continue from (its timestep count is kept; training runs
            until ``config.total_steps`` in all).
        progress: show the tqdm bar.

    Returns:
        The trained model.
    """
    if resume is not None and config.init is not None:
        raise ValueError("resume and init exclude each other: resume continues a run, init "
                         "starts a new one from a saved network")
    torch.set_num_threads(1)
    set_random_seed(config.seed)
    env = make_vec_env(config)
    if out_dir is not None:
        out_dir.mkdir(parents=True, exist_ok=True)
    if resume is not None:
        model = load_model(resume, env)
        model.tensorboard_log = str(out_dir / "tb") if out_dir is not None else None
    elif config.init is not None:
        start_from = load_model(Path(config.init))
        expected = MaskablePPO if config.algo == "ppo" else SAC
        if not isinstance(start_from, expected):
            raise ValueError(f"init: {config.init} is a {type(start_from).__name__} model, "
                             f"not a {expected.__name__} (algo {config.algo!r})")
        kwargs = {**config.hyper.get("policy_kwargs", {}), **start_from.policy_kwargs}
        model = make_model(replace(config, hyper={**config.hyper, "policy_kwargs": kwargs}),
                           env, out_dir)
        model.policy.load_state_dict(start_from.policy.state_dict())
    else:
        model = make_model(config, env, out_dir)
    callbacks: list[BaseCallback] = []
    if progress:
        callbacks.append(_Progress(config.total_steps))
    evaluator = _Evaluate(config, out_dir / "evaluations.jsonl" if out_dir else None)
    callbacks.append(evaluator)
    if out_dir is not None and config.checkpoint_every > 0:
        callbacks.append(CheckpointCallback(max(config.checkpoint_every // env.num_envs, 1),
                                            str(out_dir / "checkpoints"),
                                            name_prefix=config.algo))
    remaining = config.total_steps - model.num_timesteps
    start = time.perf_counter()
    agent_steps0 = env.agent_steps
    steps0 = model.num_timesteps
    if remaining > 0:
        model.learn(remaining, callback=CallbackList(callbacks), reset_num_timesteps=resume is None,
                    tb_log_name=config.algo)
    wall = time.perf_counter() - start
    if config.eval_every > 0:
        evaluator.record_now()
    if out_dir is not None:
        model.save(out_dir / "model.zip")
        meta = {**asdict(config), "wall_s": round(wall, 1),
                "timesteps": int(model.num_timesteps),
                "slot_steps_per_s": round((model.num_timesteps - steps0) / wall, 1)
                if wall > 0 else None,
                "agent_steps_per_s": round((env.agent_steps - agent_steps0) / wall, 1)
                if wall > 0 else None}
        (out_dir / "model.json").write_text(json.dumps(meta, indent=2) + "\n")
    return model
