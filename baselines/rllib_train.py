"""Multi-agent PPO with parameter sharing on RLlib (``scripts/train_rllib.py``).

One policy (``"shared"``, RLlib's default PPO MLP: separate actor and critic encoders) acts
for every CAV of :class:`~baselines.rllib_env.RoundaboutRllibEnv` on RLlib's new API stack
(``EnvRunner`` actors sample, the learner updates in the driver process). The worlds train on
the reward of the SB3 baselines (:data:`baselines.rl_train.REWARD_TERMS`, crash penalty
:data:`baselines.rl_train.DEFAULT_PENALTY`), so the two trainers differ only in the library.
The policy acts without action masks (RLlib's default model has none): a lane change that
``LC`` refuses is carried out as the same acceleration in the current lane, as the env does
for any planner.

Ray runs locally (``ray.init()`` on this machine's cores) unless ``address`` names a cluster
(``ray.init(address=...)``, e.g. ``"auto"`` or ``"ray://head:10001"``).

Reproducibility: RLlib orders agents by iterating over sets of agent ids (in its episodes
and connectors), so a run depends on Python's string hash seed. Runs are reproducible for a
seed when every process hashes alike: :func:`train` starts Ray's workers with
``PYTHONHASHSEED`` = :data:`HASH_SEED`, and the driver needs it too (set before Python
starts; ``scripts/train_rllib.py`` restarts itself with it, :func:`fix_hash_seed`). The
summary says whether the driver had it (``"reproducible"``).

Needs ``ray[rllib]`` (the ``rllib`` extra).
"""

from __future__ import annotations

import json
import os
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import ray
from ray.rllib.algorithms.ppo import PPOConfig
from ray.rllib.core.rl_module.default_model_config import DefaultModelConfig
from ray.rllib.core.rl_module.multi_rl_module import MultiRLModuleSpec
from ray.rllib.core.rl_module.rl_module import RLModuleSpec
from ray.rllib.utils.metrics import (
    ENV_RUNNER_RESULTS,
    EPISODE_RETURN_MEAN,
    NUM_AGENT_STEPS_SAMPLED_LIFETIME,
    NUM_ENV_STEPS_SAMPLED_LIFETIME,
)
from ray.tune.registry import register_env
from tqdm import tqdm

from baselines.rl_train import DEFAULT_PENALTY, REWARD_TERMS, check_cav_scenarios
from baselines.rllib_env import RoundaboutRllibEnv

ENV_NAME = "roundabout_rllib"
"""The name :func:`train` registers :class:`RoundaboutRllibEnv` under with Tune."""
POLICY = "shared"
"""The id of the one policy (RLModule) every CAV maps to."""
CHECKPOINT = "checkpoint"
"""Subdirectory of a run's output holding the latest algorithm checkpoint."""
HASH_SEED = "0"
"""``PYTHONHASHSEED`` of every process of a reproducible run (module docstring)."""


def fix_hash_seed() -> None:
    """Restart this Python process with ``PYTHONHASHSEED`` = :data:`HASH_SEED` unless set.

    For scripts, first thing in ``main``: the hash seed is read only when Python starts.
    """
    if os.environ.get("PYTHONHASHSEED") != HASH_SEED:
        os.environ["PYTHONHASHSEED"] = HASH_SEED
        os.execv(sys.executable, [sys.executable, *sys.argv])


def init_ray(address: str | None) -> None:
    """Start (or join, with ``address``) Ray, its workers hashing with :data:`HASH_SEED`."""
    ray.init(address=address, include_dashboard=False, log_to_driver=False,
             logging_level="ERROR",
             runtime_env={"env_vars": {"PYTHONHASHSEED": HASH_SEED}})


@dataclass(frozen=True)
class RllibConfig:
    """One RLlib training run.

    Attributes:
        scenarios: training scenarios, used in turn episode after episode in every env.
        seed: seeds the env runners' worlds (``seed`` + runner index at their first reset),
            the network initialisation and the sampling.
        timesteps: env steps (one per world step, all CAVs together) to train for; training
            stops after the first iteration that reaches it.
        num_env_runners: sampling actors (0: sample in the driver process).
        envs_per_runner: worlds each env runner steps (vectorised: one batched forward
            pass for all of them).
        train_batch: env steps per PPO iteration (over all runners).
        minibatch: agent steps per SGD minibatch.
        epochs: SGD passes over each batch.
        lr: Adam learning rate.
        gamma: discount per step.
        gae_lambda: GAE lambda.
        entropy: entropy bonus coefficient.
        clip: PPO clip parameter.
        hidden: widths of the actor's and of the critic's hidden layers.

    The defaults are the SB3 PPO baseline's (:func:`baselines.rl_train.make_model`: 16
    worlds, about 10,000 agent steps per update, 5 epochs of 2,048-step minibatches, 128x128
    tanh layers), so that the two trainers' throughputs compare like for like.
        penalty: collision and off-road penalty of the interim reward [-].
        overrides: further flat config overrides for every world.
        checkpoint_every: iterations between checkpoints (the last is always written).
    """

    scenarios: tuple[str, ...] = ("case1", "case2")
    seed: int = 0
    timesteps: int = 1_000_000
    num_env_runners: int = 2
    envs_per_runner: int = 8
    train_batch: int = 4000
    minibatch: int = 2048
    epochs: int = 5
    lr: float = 3e-4
    gamma: float = 0.99
    gae_lambda: float = 0.95
    entropy: float = 0.01
    clip: float = 0.2
    hidden: tuple[int, ...] = (128, 128)
    penalty: float = DEFAULT_PENALTY
    overrides: dict[str, Any] = field(default_factory=dict)
    checkpoint_every: int = 10

    def __post_init__(self) -> None:
        check_cav_scenarios(self.scenarios, "scenarios")
        positive = {"timesteps": self.timesteps, "envs_per_runner": self.envs_per_runner,
                    "train_batch": self.train_batch, "minibatch": self.minibatch,
                    "epochs": self.epochs, "checkpoint_every": self.checkpoint_every}
        for name, value in positive.items():
            if value < 1:
                raise ValueError(f"{name} = {value}; expected >= 1")
        if self.num_env_runners < 0:
            raise ValueError(f"num_env_runners = {self.num_env_runners}; expected >= 0")
        if not self.scenarios or not self.hidden or min(self.hidden) < 1:
            raise ValueError(f"scenarios {self.scenarios} and hidden {self.hidden} must be "
                             "non-empty, with positive widths")

    @property
    def env_config(self) -> dict[str, Any]:
        """The env config of every world: the scenarios and the training reward."""
        overrides = {"reward_model": "interim", **REWARD_TERMS,
                     "collision_penalty": self.penalty, "offroad_penalty": self.penalty,
                     **self.overrides}
        return {"scenarios": list(self.scenarios), "overrides": overrides}


def _env_creator(env_config: dict[str, Any]) -> RoundaboutRllibEnv:
    return RoundaboutRllibEnv(env_config)


def ppo_config(config: RllibConfig) -> PPOConfig:
    """RLlib's PPO config of ``config``: one shared policy for every CAV."""
    register_env(ENV_NAME, _env_creator)
    module = RLModuleSpec(model_config=DefaultModelConfig(
        fcnet_hiddens=list(config.hidden), fcnet_activation="tanh", vf_share_layers=False))
    return (
        PPOConfig()
        .environment(ENV_NAME, env_config=config.env_config)
        .env_runners(num_env_runners=config.num_env_runners,
                     num_envs_per_env_runner=config.envs_per_runner,
                     num_cpus_per_env_runner=1)
        .multi_agent(policies={POLICY}, policy_mapping_fn=_shared)
        .rl_module(rl_module_spec=MultiRLModuleSpec(rl_module_specs={POLICY: module}))
        .training(train_batch_size_per_learner=config.train_batch,
                  minibatch_size=config.minibatch, num_epochs=config.epochs,
                  lr=config.lr, gamma=config.gamma, lambda_=config.gae_lambda,
                  entropy_coeff=config.entropy, clip_param=config.clip)
        .debugging(seed=config.seed, log_level="ERROR")
    )


def _shared(agent_id: str, *args: Any, **kwargs: Any) -> str:
    """Every agent maps to the shared policy."""
    return POLICY


def module_path(run_dir: Path) -> Path:
    """Where the shared policy's RLModule lies in the checkpoint of run ``run_dir``."""
    return Path(run_dir) / CHECKPOINT / "learner_group" / "learner" / "rl_module" / POLICY


def train(config: RllibConfig, out_dir: Path, *, address: str | None = None,
          progress: bool = True) -> dict[str, Any]:
    """Train ``config`` into ``out_dir``; returns the run summary.

    Writes ``out_dir/config.json``, one line per iteration to ``out_dir/progress.jsonl``
    (env and agent steps so far, mean episode return, wall time; appended as it goes),
    the algorithm checkpoint ``out_dir/checkpoint`` every ``checkpoint_every`` iterations and
    at the end, and ``out_dir/summary.json`` (the last progress line, the total wall time
    and the steps per second after the first iteration of this call, whose wall time
    includes the env runners' start-up and first compilation).

    A rerun into the same ``out_dir`` with the same config (``timesteps`` may be larger)
    continues from the checkpoint (its step counters and iteration included; progress lines
    after it are dropped), up to ``config.timesteps``; the worlds start new episodes there,
    so a continued run is not bit-identical to an uninterrupted one. Progress lines' wall
    times count from the start of the call that wrote them.

    Args:
        config: the run.
        out_dir: output directory (created).
        address: a Ray cluster to join; ``None`` starts a local instance.
        progress: a tqdm bar over the env steps on stderr.

    Raises:
        ValueError: ``out_dir`` holds a run of another config.
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    config_file, progress_file = out_dir / "config.json", out_dir / "progress.jsonl"
    checkpoint = (out_dir / CHECKPOINT).resolve()
    resume = checkpoint.is_dir()
    if resume and config_file.exists() and not _same_run(
            json.loads(config_file.read_text()), asdict(config)):
        raise ValueError(f"{out_dir} holds a run of another config ({config_file}); choose "
                         "another output directory or the same settings (only timesteps "
                         "may differ)")
    config_file.write_text(json.dumps(asdict(config), indent=2) + "\n")
    started_ray = not ray.is_initialized()
    if started_ray:
        init_ray(address)
    start = time.perf_counter()
    algo = ppo_config(config).build_algo()
    if resume:
        algo.restore_from_path(str(checkpoint))
    record = _keep_progress(progress_file, algo.iteration if resume else 0)
    bar = tqdm(total=config.timesteps, initial=record.get("env_steps", 0), unit="step",
               desc="rllib ppo", file=sys.stderr, disable=not progress)
    first: dict[str, Any] = {}
    try:
        while record.get("env_steps", -1) < config.timesteps:
            result = algo.train()
            record = _record(result, algo.iteration, time.perf_counter() - start)
            first = first or record
            with progress_file.open("a") as fh:
                fh.write(json.dumps(record) + "\n")
            bar.update(record["env_steps"] - bar.n)
            bar.set_postfix(ret=record["episode_return_mean"])
            if algo.iteration % config.checkpoint_every == 0:
                algo.save_to_path(str(checkpoint))
        algo.save_to_path(str(checkpoint))
    finally:
        bar.close()
        algo.stop()
        if started_ray:
            ray.shutdown()
    wall = time.perf_counter() - start
    summary = {**record, "wall_time_s": round(wall, 1), **_rates(first or record, record),
               "num_env_runners": config.num_env_runners,
               "checkpoint": str(out_dir / CHECKPOINT), "module": str(module_path(out_dir)),
               "address": address or "local", "ray": ray.__version__,
               "reproducible": os.environ.get("PYTHONHASHSEED") == HASH_SEED}
    (out_dir / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    return summary


def _same_run(saved: dict[str, Any], config: dict[str, Any]) -> bool:
    """Whether two configs (as JSON) describe one run, which ``timesteps`` may extend."""
    def strip(c: dict[str, Any]) -> str:
        return json.dumps({k: v for k, v in c.items() if k != "timesteps"}, sort_keys=True)
    return strip(saved) == strip(config)


def _keep_progress(path: Path, iterations: int) -> dict[str, Any]:
    """Keep the progress lines of the first ``iterations`` iterations (those checkpointed).

    Returns:
        The last line kept, ``{}`` if none.
    """
    if not path.exists():
        return {}
    records = [json.loads(x) for x in path.read_text().splitlines() if x]
    kept = [r for r in records if r["iteration"] <= iterations]
    path.write_text("".join(json.dumps(r) + "\n" for r in kept))
    return kept[-1] if kept else {}


def agent_steps(result: dict[str, Any]) -> int:
    """Agent steps sampled so far, from the result of ``Algorithm.train``.

    RLlib reports them per agent id (a dict) or as one total.
    """
    steps = result[ENV_RUNNER_RESULTS][NUM_AGENT_STEPS_SAMPLED_LIFETIME]
    return int(sum(steps.values()) if isinstance(steps, dict) else steps)


def _record(result: dict[str, Any], iteration: int, wall: float) -> dict[str, Any]:
    """The progress line of one training iteration."""
    runners = result[ENV_RUNNER_RESULTS]
    ret = runners.get(EPISODE_RETURN_MEAN)
    return {"iteration": iteration, "env_steps": int(runners[NUM_ENV_STEPS_SAMPLED_LIFETIME]),
            "agent_steps": agent_steps(result),
            "episode_return_mean": None if ret is None else round(float(ret), 3),
            "wall_time_s": round(wall, 2)}


def _rates(first: dict[str, Any], last: dict[str, Any]) -> dict[str, float | None]:
    """Steps per second of wall time after the first iteration.

    The first iteration's wall time includes the env runners' start-up; with a single
    iteration the rates are ``None``.
    """
    wall = last["wall_time_s"] - first["wall_time_s"]
    if last is first or wall <= 0:
        return {"agent_steps_per_s": None, "env_steps_per_s": None}
    return {"agent_steps_per_s": round((last["agent_steps"] - first["agent_steps"]) / wall, 1),
            "env_steps_per_s": round((last["env_steps"] - first["env_steps"]) / wall, 1)}
