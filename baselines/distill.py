"""An MCTS-distilled policy: behaviour cloning of a teacher planner plus DAgger relabelling.

The student is a :class:`~sb3_contrib.MaskablePPO` policy network (the RL baselines'
observation space, action masks and file format, so it loads as any saved PPO model and can
be fine-tuned by PPO). Training runs in rounds (:func:`distill`):

1. **Collect.** Episodes of the training scenarios are driven, in round 0 by the teacher
   (behaviour cloning), in every later round by the student of the round before (DAgger:
   Ross, Gordon and Bagnell, 2011, with the mixing weight ``beta`` = 1 in round 0 and 0
   after). On every step the teacher plans on the same observations and snapshot, and each
   live CAV's observation, action mask and the teacher's action are recorded. The teacher
   sees only what any planner sees (the information boundary of
   :mod:`roundabout_env.boundary`).
2. **Fit.** The student is trained on all the data so far (DAgger aggregates) by
   minimising the masked cross-entropy of the teacher's actions, the braking ones weighted
   ``brake_weight`` (:class:`DistillConfig`).
3. **Evaluate** the deterministic student on held-out seeds (``evaluations.jsonl``).

The result is the student of the round that collided least on the episodes it drove
(:func:`distill`): successive students differ a lot (5% to 27% of 60 Case 2 episodes with
a collision between neighbouring rounds, measured), and the last is not the best.

Why not the ``imitation`` library: its BC and DAgger take a single-agent Gym env and an
expert that maps one observation to one action; the teacher here plans jointly for every
CAV from the world snapshot, and the student needs the action masks, which ``imitation``'s
BC does not pass to the policy. The loop is short enough to own.

Every round writes its data (``round_K.npz``) and its evaluation row as it finishes; a rerun
with the same ``out`` and settings continues after the last finished round (with more
``rounds``, it extends the run: the result is the same as one run of that many rounds).
Collection episodes are seeded ``episode_seed(seed + COLLECT_SEED_OFFSET + round, i)``,
evaluation episodes as the RL training's (:data:`baselines.rl_train.EVAL_SEED_OFFSET`), so
neither meets the benchmark's seeds; the whole run is reproducible for a seed.
"""

from __future__ import annotations

import json
import multiprocessing
import sys
import time
from collections.abc import Iterator
from concurrent.futures import ProcessPoolExecutor
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from sb3_contrib import MaskablePPO
from tqdm import tqdm

import planners
from baselines.rl import SB3Policy, action_masks, load_model
from baselines.rl_train import EVAL_SEED_OFFSET, check_cav_scenarios, run_policy
from baselines.vec_env import RoundaboutVecEnv
from roundabout_env.actions import ACCEL_FRACTIONS, N_ACCEL
from roundabout_env.aggregate import aggregate
from roundabout_env.env import Snapshot
from roundabout_env.episode import episode_seed, run_episode

COLLECT_SEED_OFFSET = 2_000_003
"""Collection episodes of round ``k`` use ``episode_seed(seed + COLLECT_SEED_OFFSET + k, i)``."""


@dataclass(frozen=True)
class DistillConfig:
    """One distillation run.

    Attributes:
        teacher: planner name of the teacher (any registered planner with discrete actions).
        scenarios: training (and evaluation) scenario presets.
        episodes: collection episodes per scenario and round.
        rounds: rounds in all; round 0 is behaviour cloning, the others DAgger.
        seed: seeds the episodes, the network initialisation and the minibatch order.
        epochs: passes over the aggregated data per round.
        batch_size: minibatch size [samples].
        learning_rate: Adam learning rate.
        net_arch: hidden layer widths of the policy (and value) network.
        brake_weight: loss weight of the samples whose teacher action brakes (a negative
            acceleration, :data:`~roundabout_env.actions.ACCEL_FRACTIONS`), the others
            weighing 1 [-]. Braking is the rare, safety-critical class (about 3% of the
            teacher's actions on its own states); with weight 1 the student learns to keep
            its speed where the teacher brakes (README, "The MCTS distilled into a policy
            network", measured).
        eval_episodes: held-out evaluation episodes per scenario and round.
    """

    teacher: str = "mcts-d8"
    scenarios: tuple[str, ...] = ("case1", "case2")
    episodes: int = 50
    rounds: int = 4
    seed: int = 0
    epochs: int = 30
    batch_size: int = 512
    learning_rate: float = 1e-3
    net_arch: tuple[int, ...] = (256, 256)
    brake_weight: float = 5.0
    eval_episodes: int = 20

    def __post_init__(self) -> None:
        if not planners.is_known(self.teacher):
            raise ValueError(f"teacher: unknown planner {self.teacher!r}; known: "
                             f"{planners.names()}")
        check_cav_scenarios(self.scenarios, "scenarios")
        for name in ("episodes", "rounds", "epochs", "batch_size"):
            value = getattr(self, name)
            if not isinstance(value, int) or value < 1:
                raise ValueError(f"{name} = {value!r}; expected a positive int")
        if not self.brake_weight > 0:
            raise ValueError(f"brake_weight = {self.brake_weight!r}; expected > 0")
        if not self.learning_rate > 0:
            raise ValueError(f"learning_rate = {self.learning_rate!r}; expected > 0")
        if not self.net_arch or any(not isinstance(w, int) or w < 1 for w in self.net_arch):
            raise ValueError(f"net_arch = {self.net_arch!r}; expected positive layer widths")
        if not isinstance(self.eval_episodes, int) or self.eval_episodes < 1:
            raise ValueError(f"eval_episodes = {self.eval_episodes!r}; expected a positive int")
        if not isinstance(self.seed, int) or self.seed < 0:
            raise ValueError(f"seed = {self.seed!r}; expected an int >= 0")


class Labeller:
    """Acts with the teacher or the student and records the teacher's label on every step.

    Args:
        teacher: the planner whose actions are the labels.
        student: the policy that drives, or ``None`` (the teacher drives).
    """

    def __init__(self, teacher: Any, student: SB3Policy | None) -> None:
        self.teacher = teacher
        self.student = student
        self.obs: list[np.ndarray] = []
        self.masks: list[np.ndarray] = []
        self.labels: list[int] = []
        self.agreed = 0

    def reset(self, seed: int | None = None) -> None:
        """Reset the teacher and the student.

        Args:
            seed: the planner seed ``run_episode`` passes (the teacher's own stream).
        """
        self.teacher.reset(seed)
        if self.student is not None:
            self.student.reset(seed)

    def act(self, observations: dict[str, np.ndarray], snapshot: Snapshot) -> dict[str, Any]:
        """The driver's actions; the teacher's are recorded for every live CAV.

        Appends ``[A, D]`` observations, ``[A, n_actions]`` bool masks and ``A`` labels
        for the ``A`` live CAVs of ``snapshot``.

        Args:
            observations: agent -> observation ``[D]``.
            snapshot: what planners see of the world.

        Returns:
            agent -> discrete action: the teacher's, or the student's when it drives.
        """
        labels = self.teacher.act(observations, snapshot)
        agents = list(snapshot.agents)
        if agents:
            self.obs.append(np.stack([observations[a] for a in agents]))
            self.masks.append(action_masks(snapshot, agents))
            self.labels.extend(int(labels[a]) for a in agents)
        if self.student is None:
            return labels
        actions = self.student.act(observations, snapshot)
        self.agreed += sum(int(actions[a]) == int(labels[a]) for a in agents)
        return actions


def _collect(job: tuple[str, str, int, str | None]) -> dict[str, Any]:
    """One collection episode (a backend worker's function)."""
    teacher, scenario, seed, student_path = job
    torch.set_num_threads(1)
    student = SB3Policy(student_path, name="student") if student_path else None
    labeller = Labeller(planners.make(teacher), student)
    result = run_episode(scenario, labeller, seed)
    return {"obs": labeller.obs, "masks": labeller.masks,
            "labels": np.array(labeller.labels, dtype=np.int64),
            "agreed": labeller.agreed, "metrics": result.metrics}


def collect(config: DistillConfig, round_index: int, student_path: Path | None,
            workers: int, progress: bool = True) -> dict[str, Any]:
    """Run one round's collection episodes on ``workers`` processes.

    Returns:
        ``obs [N, D]``, ``masks [N, n_actions]``, ``labels [N]`` in episode order, and the
        round's ``agreement`` (share of the student's actions equal to the teacher's on the
        student's own states; ``None`` when the teacher drove) and the driving policy's
        ``drive`` figures per scenario.

    Raises:
        ValueError: ``workers < 1``, or no episode had a live CAV step to label.
        Exception: whatever an episode raised (the pool's remaining episodes are cancelled).
    """
    if workers < 1:
        raise ValueError(f"workers = {workers!r}; expected >= 1")
    jobs = [(config.teacher, scenario,
             episode_seed(config.seed + COLLECT_SEED_OFFSET + round_index, i),
             None if student_path is None else str(student_path))
            for scenario in config.scenarios for i in range(config.episodes)]
    ordered: list[dict[str, Any]] = []
    with tqdm(total=len(jobs), desc=f"round {round_index} collect", unit="ep",
              file=sys.stderr, disable=not progress) as bar:
        if workers == 1:
            results: Iterator[dict[str, Any]] = map(_collect, jobs)
            ordered = [_tick(bar, r) for r in results]
        else:
            context = multiprocessing.get_context("spawn")
            with ProcessPoolExecutor(workers, mp_context=context) as pool:
                ordered = [_tick(bar, r) for r in pool.map(_collect, jobs)]
    labels = np.concatenate([r["labels"] for r in ordered])
    if not len(labels):
        raise ValueError(f"round {round_index}: no live CAV step in {len(jobs)} episodes of "
                         f"{config.scenarios}; nothing to label")
    drive = {scenario: aggregate([r["metrics"] for job, r in zip(jobs, ordered, strict=True)
                                  if job[1] == scenario]) for scenario in config.scenarios}
    return {"obs": np.concatenate([x for r in ordered for x in r["obs"]]),
            "masks": np.concatenate([x for r in ordered for x in r["masks"]]),
            "labels": labels,
            "agreement": None if student_path is None
            else sum(r["agreed"] for r in ordered) / max(len(labels), 1),
            "drive": drive}


def _tick(bar: tqdm, result: dict[str, Any]) -> dict[str, Any]:
    """Count one finished episode on the progress bar; returns ``result``."""
    bar.update(1)
    return result


def make_student(config: DistillConfig) -> MaskablePPO:
    """A fresh student: a MaskablePPO model with the RL baselines' spaces."""
    env = RoundaboutVecEnv([config.scenarios[0]], seed=config.seed, action_type="discrete")
    return MaskablePPO("MlpPolicy", env, seed=config.seed, device="cpu", verbose=0,
                       policy_kwargs={"net_arch": list(config.net_arch)})


def fit(model: MaskablePPO, obs: np.ndarray, masks: np.ndarray, labels: np.ndarray,
        config: DistillConfig, round_index: int) -> dict[str, float]:
    """Minimise the masked cross-entropy of ``labels`` over ``config.epochs`` epochs.

    Each sample weighs ``config.brake_weight`` if its label brakes, else 1 (the loss of a
    minibatch is the weighted mean). Samples whose label the mask forbids (the teacher
    asking for a lane change that the env would refuse, well under 1% of them) are left out
    and counted.

    Args:
        model: the student, trained in place.
        obs: ``[N, D]`` observations.
        masks: ``[N, n_actions]`` action masks (bool).
        labels: ``[N]`` teacher actions.
        config: the run (epochs, batch size, learning rate, seed).
        round_index: the round (seeds the minibatch order).

    Returns:
        ``loss`` (the last epoch's minibatch losses, each a weighted mean cross-entropy,
        averaged by minibatch size), ``accuracy`` (share of the fitted samples, those with
        an allowed label, whose masked argmax is the label, after fitting), ``samples``
        (fitted) and ``masked_out`` (labels the mask forbids).
    """
    allowed = masks[np.arange(len(labels)), labels]
    obs_t = torch.as_tensor(obs[allowed], dtype=torch.float32)
    masks_t = torch.as_tensor(masks[allowed])
    labels_t = torch.as_tensor(labels[allowed])
    brakes = np.asarray(ACCEL_FRACTIONS)[labels[allowed] % N_ACCEL] < 0
    weights_t = torch.as_tensor(np.where(brakes, config.brake_weight, 1.0), dtype=torch.float32)
    policy = model.policy
    policy.set_training_mode(True)
    optimiser = torch.optim.Adam(policy.parameters(), lr=config.learning_rate)
    generator = torch.Generator().manual_seed(config.seed * 1000 + round_index)
    n = len(labels_t)
    loss_sum = 0.0
    for _ in range(config.epochs):
        order = torch.randperm(n, generator=generator)
        loss_sum = 0.0
        for start in range(0, n, config.batch_size):
            batch = order[start:start + config.batch_size]
            dist = policy.get_distribution(obs_t[batch], action_masks=masks_t[batch])
            w = weights_t[batch]
            loss = -(w * dist.log_prob(labels_t[batch])).sum() / w.sum()
            optimiser.zero_grad()
            loss.backward()
            optimiser.step()
            loss_sum += float(loss.detach()) * len(batch)
    policy.set_training_mode(False)
    with torch.no_grad():
        dist = policy.get_distribution(obs_t, action_masks=masks_t)
        accuracy = float((dist.distribution.probs.argmax(dim=1) == labels_t).float().mean())
    return {"loss": loss_sum / max(n, 1), "accuracy": accuracy, "samples": int(n),
            "masked_out": int((~allowed).sum())}


def evaluate(model: MaskablePPO, config: DistillConfig) -> dict[str, Any]:
    """The deterministic student on ``config.eval_episodes`` held-out seeds per scenario.

    Returns:
        ``{scenario: aggregate figures}``.
    """
    return run_policy(SB3Policy(model, name="distilled"), config.scenarios,
                      config.seed + EVAL_SEED_OFFSET, config.eval_episodes)


def distill(config: DistillConfig, out: Path, *, workers: int = 2,
            progress: bool = True) -> MaskablePPO:
    """Run (or continue) a distillation; see the module docstring.

    Writes under ``out``: ``round_K.npz`` (the data of round ``K``), ``student_K.zip`` and
    ``.json`` (the student after round ``K``), ``evaluations.jsonl`` (one row per round:
    samples, fit loss and accuracy, DAgger agreement, the driving policy's and the held-out
    figures),
    and ``model.zip`` / ``model.json`` (the selected student, the config and the selection).

    The selected student is the one with the fewest collision episodes (mean over the
    scenarios) on the episodes it drove: student ``k`` drove round ``k + 1``'s collection,
    the last one drives, alone, the ``episodes`` seeds per scenario a next round would
    have. Those are training seeds, not the benchmark's; ties go to the later student.

    Returns:
        The selected student.
    """
    out.mkdir(parents=True, exist_ok=True)
    torch.set_num_threads(1)
    torch.manual_seed(config.seed)
    config_file = out / "config.json"
    if config_file.exists() and not _same_run(json.loads(config_file.read_text()), config):
        raise ValueError(f"{out} holds a run with another config ({config_file}); use a new "
                         "--out or the same settings (only --rounds may grow)")
    config_file.write_text(json.dumps(_jsonable(config), indent=2) + "\n")
    model = make_student(config)
    evaluations = out / "evaluations.jsonl"
    rows = [json.loads(line) for line in evaluations.read_text().splitlines()
            ] if evaluations.exists() else []
    rows = rows[:config.rounds]
    data: list[dict[str, np.ndarray]] = []
    start = time.perf_counter()
    for k in range(config.rounds):
        student_file = out / f"student_{k}.zip"
        data_file = out / f"round_{k}.npz"
        if k < len(rows) and rows[k]["round"] == k and student_file.exists() \
                and data_file.exists():
            with np.load(data_file) as saved:
                data.append({key: saved[key] for key in ("obs", "masks", "labels")})
            model = load_model(student_file)
            continue
        if len(rows) > k:  # this round is done again: drop its row and any later ones
            rows = rows[:k]
            evaluations.write_text("".join(json.dumps(r) + "\n" for r in rows))
        previous = out / f"student_{k - 1}.zip" if k > 0 else None
        round_start = time.perf_counter()
        batch = collect(config, k, previous, workers, progress)
        np.savez_compressed(data_file, obs=batch["obs"], masks=batch["masks"],
                            labels=batch["labels"])
        data.append({key: batch[key] for key in ("obs", "masks", "labels")})
        stats = fit(model, *(np.concatenate([d[key] for d in data])
                             for key in ("obs", "masks", "labels")), config, k)
        model.save(student_file)
        student_file.with_suffix(".json").write_text(json.dumps({"algo": "ppo"}) + "\n")
        row = {"round": k, "driver": "teacher" if k == 0 else "student",
               "agreement": batch["agreement"], **stats,
               "wall_s": round(time.perf_counter() - round_start, 1),
               "drive": batch["drive"], **evaluate(model, config)}
        with evaluations.open("a") as fh:
            fh.write(json.dumps(row) + "\n")
        rows.append(row)
    last_drive = run_policy(SB3Policy(model, name="student"), config.scenarios,
                            config.seed + COLLECT_SEED_OFFSET + config.rounds, config.episodes)
    drives = [rows[k + 1]["drive"] for k in range(config.rounds - 1)] + [last_drive]
    selected = select_student(drives)
    model = load_model(out / f"student_{selected}.zip")
    model.save(out / "model.zip")
    meta = {"algo": "ppo", "distilled": _jsonable(config),
            "labels": int(sum(len(d["labels"]) for d in data)),
            "selected_round": selected,
            "drive_collision_rate": [_collision_rate(d) for d in drives],
            "last_drive": last_drive,
            "rounds_wall_s": round(sum(r["wall_s"] for r in rows), 1),
            "wall_s_this_run": round(time.perf_counter() - start, 1)}
    (out / "model.json").write_text(json.dumps(meta, indent=2) + "\n")
    return model


def select_student(drives: list[dict[str, Any]]) -> int:
    """The round whose student collided least on the episodes it drove.

    Args:
        drives: per round ``k``, the ``{scenario: aggregate figures}`` of the episodes
            student ``k`` drove (round ``k + 1``'s collection; for the last round, the
            seeds a next round would have).

    Returns:
        The round with the lowest mean collision rate over the scenarios; ties go to the
        later round.
    """
    return min(range(len(drives)), key=lambda k: (_collision_rate(drives[k]), -k))


def _collision_rate(drive: dict[str, Any]) -> float:
    """Mean over the scenarios of the share of episodes with a CAV collision."""
    return float(np.mean([figures["collision_rate"] for figures in drive.values()]))


def _same_run(saved: dict[str, Any], config: DistillConfig) -> bool:
    """Whether ``config`` continues the run saved as ``saved`` (only ``rounds`` may differ)."""
    return {**saved, "rounds": config.rounds} == _jsonable(config)


def _jsonable(config: DistillConfig) -> dict[str, Any]:
    """The config as JSON values (tuples as lists)."""
    return json.loads(json.dumps(asdict(config)))
