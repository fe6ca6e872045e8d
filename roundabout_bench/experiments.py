"""The benchmark's experiments by name: a scenario and its variants (config overrides).

Every variant is a set of flat config overrides (:func:`roundabout_env.config.apply_overrides`)
of the world the episode runs in. Planners that read ``snapshot.params`` (every model-based
one) see the same values, so ``d_min``, ``credit_method`` and ``uncertainty_model`` change
what the planner assumes while the simulated world stays the same.

* ``case1``, ``case2``: the paper's Case 1 (4 CAVs) and Case 2 (4 CAVs + 4 HDVs).
* ``penetration``: CAV share 20% to 100% as in the paper's Fig. 10 (1/5, 2/6, 3/7, 4/7, 4/6,
  6/6 CAVs/vehicles; one HDV starts on the ring when there is one).
* ``ablation-dmin``: ``d_min`` in {1, 2, 3} m (``SafetyConfig.d_min``), on Case 2.
* ``ablation-reward``: credit allocation equal, distance-weighted, Shapley
  (``PaperRewardConfig.credit_method``), on Case 2.
* ``ablation-uncertainty``: the planner's HDV prediction model deterministic IDM,
  lane-agnostic, lane-specific (``SafetyConfig.uncertainty_model``), on Case 2. The
  simulated HDVs keep their default lane-specific noise (``HdvConfig.noise_model``): the
  ablation changes the model, not the world it is tested in.
* ``information``: the planners' view of the HDVs, ``sensed`` (the default: what the CAVs
  sense and share, ``roundabout_env.boundary``) or ``oracle`` (every driver's true exit,
  lane plan, desired speed and critical gap), on Case 2: what privileged knowledge is worth.
* ``scaling``: 1 to 8 CAVs and no HDV (``penetration`` preset), for decision latency vs N.
* ``demand``: Poisson arrivals at 150, 300 and 450 veh/h per arm (``demand`` preset: 120 s
  of arrivals, 25% CAVs, 180 s limit).

The stress experiments sweep the HDVs' failure modes (``HdvConfig``) on Case 2 and load the
network with demand; together with ``information`` they are the ``stress`` suite
(:data:`SUITES`):

* ``stress-forced``: share of drivers forcing their entry (``HdvConfig.forced_entry_share``)
  0, 2% (the default), 5% and 10%, on Case 2.
* ``stress-aggressive``: shares of cautious / normal / aggressive drivers
  (``HdvConfig.type_shares``) (0.2, 0.6, 0.2) (the default), (0.1, 0.5, 0.4) and
  (0.0, 0.4, 0.6), on Case 2; ``Variant.value`` is the aggressive share.
* ``stress-reaction``: extra reaction delay of every driver (``HdvConfig.reaction_delay``)
  0 (the default), 0.5, 1.0 and 1.5 s, on Case 2.
* ``stress-demand``: the ``demand`` preset at :data:`STRESS_FLOWS`, 60% and 90% of
  :data:`CAPACITY_PER_ARM` per arm.

The ``capacity`` experiment is not an episode suite (no planner, HDVs only, one long run per
point) and so not in :data:`EXPERIMENTS`: it is :mod:`roundabout_bench.capacity`, which
``scripts/capacity.py`` sweeps.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any


@dataclass(frozen=True)
class Variant:
    """One cell of an experiment.

    Attributes:
        name: label in records, tables and figures.
        overrides: flat config overrides of the scenario preset.
        value: the swept quantity as a number for plots (CAV share, ``d_min`` [m], CAV
            count, flow [veh/h]), ``None`` when it is categorical.
    """

    name: str
    overrides: dict[str, Any] = field(default_factory=dict)
    value: float | None = None


@dataclass(frozen=True)
class Experiment:
    """A named experiment.

    Attributes:
        name: experiment name (``--experiments``).
        scenario: scenario preset (``roundabout_env.scenarios.PRESETS``).
        variants: its cells, in table order.
        description: one line for tables.
        axis: label of ``Variant.value`` in figures (empty for categorical variants).
    """

    name: str
    scenario: str
    variants: tuple[Variant, ...]
    description: str
    axis: str = ""

    @property
    def is_sweep(self) -> bool:
        """Whether the experiment has more than one variant."""
        return len(self.variants) > 1


DEFAULT = "default"
"""Variant name of a single-cell experiment."""


def _penetration() -> tuple[Variant, ...]:
    cells = ((1, 5), (2, 6), (3, 7), (4, 7), (4, 6), (6, 6))
    return tuple(Variant(f"{c}/{n}", {"n_cav": c, "n_hdv": n - c,
                                      "hdv_on_ring": min(1, n - c)}, c / n) for c, n in cells)


CAPACITY_PER_ARM = 800.0
"""Entry capacity of one arm of the default HDV model [veh/h]: the all-arms-saturated
point of ``python scripts/capacity.py --seeds 3`` (804 veh/h entering per arm, 2026-12-15,
``docs/capacity.csv``; 0.63 of HCM 2010 there, while one saturated entry is within 15% of
it); the stress flows are shares of it. Re-measure it when the driver model changes."""
STRESS_FLOW_SHARES = (0.6, 0.9)
"""Demand of ``stress-demand`` as shares of :data:`CAPACITY_PER_ARM` [-]."""
STRESS_FLOWS = tuple(share * CAPACITY_PER_ARM for share in STRESS_FLOW_SHARES)
"""Arm flows of ``stress-demand`` (the ``demand`` preset's ``flow``) [veh/h per arm]."""
FORCED_ENTRY_SHARES = (0.0, 0.02, 0.05, 0.10)
"""Levels of ``stress-forced`` (``HdvConfig.forced_entry_share``) [-]."""
TYPE_SHARES = ((0.2, 0.6, 0.2), (0.1, 0.5, 0.4), (0.0, 0.4, 0.6))
"""Levels of ``stress-aggressive``: cautious / normal / aggressive shares
(``HdvConfig.type_shares``) [-]."""
REACTION_DELAYS = (0.0, 0.5, 1.0, 1.5)
"""Levels of ``stress-reaction`` (``HdvConfig.reaction_delay``) [s]."""


def _types(shares: tuple[float, float, float]) -> Variant:
    name = "types=" + "/".join(f"{x:g}" for x in shares)
    return Variant(name, {"type_shares": shares}, shares[2])


EXPERIMENTS: dict[str, Experiment] = {e.name: e for e in (
    Experiment("case1", "case1", (Variant(DEFAULT),), "Case 1: 4 CAVs (ROP 100%)"),
    Experiment("case2", "case2", (Variant(DEFAULT),), "Case 2: 4 CAVs + 4 HDVs (ROP 50%)"),
    Experiment("penetration", "penetration", _penetration(),
               "CAV penetration 20%-100% (CAVs/vehicles)", "CAV share [-]"),
    Experiment("ablation-dmin", "case2",
               tuple(Variant(f"d_min={d:g}", {"d_min": d}, d) for d in (1.0, 2.0, 3.0)),
               "Case 2, minimum safe distance d_min", "d_min [m]"),
    Experiment("ablation-reward", "case2",
               tuple(Variant(m, {"credit_method": m})
                     for m in ("equal", "distance_weighted", "shapley")),
               "Case 2, reward allocation"),
    Experiment("ablation-uncertainty", "case2",
               tuple(Variant(m, {"uncertainty_model": m})
                     for m in ("deterministic", "lane_agnostic", "lane_specific")),
               "Case 2, planner's HDV uncertainty model"),
    Experiment("information", "case2",
               tuple(Variant(v, {"planner_view": v}) for v in ("sensed", "oracle")),
               "Case 2, planners' view: what the CAVs sense vs the true drivers (oracle)"),
    Experiment("scaling", "penetration",
               tuple(Variant(f"N={n}", {"n_cav": n, "n_hdv": 0, "hdv_on_ring": 0}, n)
                     for n in range(1, 9)),
               "decision latency vs number of CAVs (no HDV)", "CAVs N"),
    Experiment("demand", "demand",
               tuple(Variant(f"flow={q:g}", {"flow": q}, q) for q in (150.0, 300.0, 450.0)),
               "Poisson demand per arm, 25% CAVs, 180 s", "flow per arm [veh/h]"),
    Experiment("stress-forced", "case2",
               tuple(Variant(f"forced={x:g}", {"forced_entry_share": x}, x)
                     for x in FORCED_ENTRY_SHARES),
               "Case 2, share of HDVs forcing their entry", "forced-entry share [-]"),
    Experiment("stress-aggressive", "case2", tuple(map(_types, TYPE_SHARES)),
               "Case 2, cautious/normal/aggressive HDV shares", "aggressive share [-]"),
    Experiment("stress-reaction", "case2",
               tuple(Variant(f"delay={x:g}", {"reaction_delay": x}, x)
                     for x in REACTION_DELAYS),
               "Case 2, extra HDV reaction delay", "reaction delay [s]"),
    Experiment("stress-demand", "demand",
               tuple(Variant(f"flow={q:g}", {"flow": q}, q) for q in STRESS_FLOWS),
               f"Poisson demand at {'% and '.join(f'{100 * x:g}' for x in STRESS_FLOW_SHARES)}%"
               " of the measured capacity per arm", "flow per arm [veh/h]"),
)}

DEFAULT_EXPERIMENTS = ("case1", "case2")
"""The default suite's experiments."""

SUITES: dict[str, tuple[str, ...]] = {
    "default": DEFAULT_EXPERIMENTS,
    "stress": ("stress-forced", "stress-aggressive", "stress-reaction", "information",
               "stress-demand"),
}
"""Named experiment lists (``scripts/benchmark.py --suite``)."""
STRESS_PLANNERS = ("mcts-d8", "mcts-baseline", "nash", "stackelberg", "idm", "ppo")
"""Planners of the ``stress`` suite when ``--planners`` is not given."""


def experiment(name: str) -> Experiment:
    """The experiment called ``name``.

    Raises:
        ValueError: unknown name (listing the known ones).
    """
    if name not in EXPERIMENTS:
        raise ValueError(f"unknown experiment {name!r}; known experiments: "
                         f"{', '.join(EXPERIMENTS)}")
    return EXPERIMENTS[name]
