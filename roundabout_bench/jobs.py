"""The episode jobs of a benchmark run, their keys and their seeds.

Episode ``i`` of every cell uses the seed ``episode_seed(base_seed, i)``, the same for every
planner and every variant (common random numbers: the planners face the same draws of start
positions, routes and drivers). A job's key names everything that defines the episode, so a
rerun recognises what is done.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from roundabout_bench.experiments import experiment
from roundabout_env.episode import episode_seed


@dataclass(frozen=True)
class Job:
    """One episode to run.

    Attributes:
        planner: registered planner name (``planners.make``) or a ``"module:attribute"``
            factory path, constructed in the worker.
        experiment: experiment name.
        variant: variant name.
        scenario: scenario preset.
        episode: episode index ``i``.
        base_seed: the run's ``--seed`` ``S``.
        seed: ``episode_seed(S, i)``.
        overrides: flat config overrides (the variant's and the run's ``--override``).
        extra: the run's ``--override`` alone (part of the key).
    """

    planner: str
    experiment: str
    variant: str
    scenario: str
    episode: int
    base_seed: int
    seed: int
    overrides: dict[str, Any] = field(default_factory=dict)
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def key(self) -> str:
        """Unique name of the episode, e.g. ``idm/case2/default/S0/ep3``."""
        key = (f"{self.planner}/{self.experiment}/{self.variant}/S{self.base_seed}/"
               f"ep{self.episode}")
        if self.extra:
            key += "/" + ",".join(f"{k}={self.extra[k]!r}" for k in sorted(self.extra))
        return key

    @property
    def cell(self) -> tuple[str, str, str]:
        """``(planner, experiment, variant)``: the summary row the job belongs to."""
        return self.planner, self.experiment, self.variant


DEMAND_SCENARIO = "demand"
"""Scenario preset whose cells take ``demand_episodes`` (``--demand-episodes``)."""


def make_jobs(planner_names: list[str], experiment_names: list[str], episodes: int,
              base_seed: int, extra: dict[str, Any] | None = None,
              demand_episodes: int | None = None,
              variant_names: list[str] | None = None) -> list[Job]:
    """Every job of a run, episode index outermost so that all cells progress together.

    Args:
        planner_names: planners in table order.
        experiment_names: experiments in table order.
        episodes: episodes per cell.
        base_seed: the run's seed.
        extra: overrides applied to every experiment (``--override``).
        demand_episodes: episodes per cell of the experiments on the ``demand`` preset
            (``None``: ``episodes``). Episode ``i`` has the same seed in every cell, so the
            cells with fewer episodes share the first seeds of the others.
        variant_names: only the variants of these names (``None``: every variant); each
            experiment must have one of them. A variant keeps its name, key and seeds, so a
            later run of the whole experiment into the same directory reuses its episodes.

    Raises:
        ValueError: ``episodes`` or ``demand_episodes`` < 1, an unknown experiment, an
            ``extra`` key that a variant also sets, or ``variant_names`` that name a variant
            of none of the experiments or none of an experiment's (listing theirs).
    """
    demand_episodes = episodes if demand_episodes is None else demand_episodes
    for label, n in (("episodes", episodes), ("demand_episodes", demand_episodes)):
        if n < 1:
            raise ValueError(f"{label} must be >= 1, got {n}")
    extra = dict(extra or {})
    chosen = experiments_variants(experiment_names, variant_names)
    cells = []
    for name in experiment_names:
        exp = experiment(name)
        for variant in exp.variants:
            if variant.name not in chosen[name]:
                continue
            clash = sorted(set(extra) & set(variant.overrides))
            if clash:
                raise ValueError(f"override {clash} clashes with experiment {name!r}, "
                                 f"variant {variant.name!r}, which sets it itself")
            cells.append((exp, variant))
    count = {exp.name: demand_episodes if exp.scenario == DEMAND_SCENARIO else episodes
             for exp, _ in cells}
    return [Job(planner, exp.name, variant.name, exp.scenario, i, base_seed,
                episode_seed(base_seed, i), {**variant.overrides, **extra}, extra)
            for i in range(max(episodes, demand_episodes)) for exp, variant in cells
            if i < count[exp.name] for planner in planner_names]


def experiments_variants(experiment_names: list[str],
                         variant_names: list[str] | None) -> dict[str, set[str]]:
    """The variant names of each experiment that a run keeps.

    Args:
        experiment_names: experiments of the run.
        variant_names: variants to keep (``None``: all of them).

    Returns:
        ``{experiment: names kept}``.

    Raises:
        ValueError: an unknown experiment, a name of ``variant_names`` that no experiment of
            the run has, or an experiment that keeps none of its variants (listing them).
    """
    names = {name: [v.name for v in experiment(name).variants] for name in experiment_names}
    if variant_names is None:
        return {name: set(v) for name, v in names.items()}
    known = {v for vs in names.values() for v in vs}
    unknown = [v for v in variant_names if v not in known]
    if unknown:
        raise ValueError(f"variant(s) {', '.join(map(repr, unknown))} not in experiments "
                         f"{', '.join(experiment_names)}; their variants: "
                         f"{', '.join(sorted(known))}")
    kept = {name: set(vs) & set(variant_names) for name, vs in names.items()}
    for name, vs in kept.items():
        if not vs:
            raise ValueError(f"experiment {name!r} has none of the variants "
                             f"{', '.join(variant_names)}; its variants: "
                             f"{', '.join(names[name])}")
    return kept
