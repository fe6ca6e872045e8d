"""Typed, validated configuration of the roundabout world.

Every config is a frozen dataclass; each field's docstring-comment gives its unit. Bad values
raise ``ValueError`` naming the field, and :func:`apply_overrides` rejects unknown keys by
name, so a typo never silently falls back to a default. :class:`RoadConfig` is defined in
``road_config.py`` (the geometry builds from it alone) and the kernel vector's layout in
``kernel_params.py``; both import nothing from this module.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field, fields, replace
from functools import cached_property, lru_cache
from typing import TYPE_CHECKING, Any

from roundabout_env.credit import CREDIT_METHODS
from roundabout_env.kernel_params import KERNEL_NAMES, NOISE_CODES
from roundabout_env.road_config import RoadConfig
from roundabout_env.validation import non_negative, positive, require

if TYPE_CHECKING:
    import numpy as np

    from roundabout_env.geometry import Geometry

NOISE_MODELS = ("lane_specific", "lane_agnostic", "none")
REWARD_MODELS = ("paper", "interim")
ARRIVALS = ("distance", "meet")
"""Values of :attr:`ScenarioConfig.arrival`."""


@dataclass(frozen=True)
class VehicleConfig:
    """Footprint shared by all vehicles."""

    length: float = 4.5
    """Vehicle length [m]."""
    width: float = 1.8
    """Vehicle width [m]."""

    def __post_init__(self) -> None:
        positive(self, "length", "width")


@dataclass(frozen=True)
class DynamicsConfig:
    """Kinematics, control limits, lane keeping and lane changing (paper Sec. III-A)."""

    dt: float = 0.2
    """Simulation and planning time step [s]."""
    v_max: float = 10.0
    """Speed bound; speeds are saturated to ``[0, v_max]`` [m/s]."""
    v_des: float = 6.0
    """Desired CAV speed [m/s]."""
    a_max: float = 3.0
    """Bound on the CAV acceleration command ``|a|`` [m/s^2]."""
    phi_dot_max: float = 1.0
    """Bound on the relative heading rate command ``|phi_dot|`` [rad/s]."""
    lk_lateral_time: float = 1.2
    """Lane keeper: time constant for closing the lateral offset [s]."""
    lk_heading_time: float = 0.4
    """Lane keeper: time constant for reaching the desired relative heading [s]."""
    lk_max_heading: float = 0.35
    """Lane keeper: largest relative heading it asks for [rad]."""
    lk_full_speed: float = 2.0
    """Lane keeper: below this speed its heading rate is scaled down linearly [m/s]."""
    lc_front_gap: float = 8.0
    """Gap condition Z: no vehicle in the target lane within this arc distance ahead
    (centre to centre) [m]."""
    lc_rear_gap: float = 10.0
    """Gap condition Z: no vehicle in the target lane within this arc distance behind
    (centre to centre) [m]."""

    def __post_init__(self) -> None:
        positive(self, "dt", "v_max", "v_des", "a_max", "phi_dot_max", "lk_lateral_time",
                 "lk_heading_time", "lk_max_heading", "lk_full_speed", "lc_front_gap",
                 "lc_rear_gap")
        require(self.v_des <= self.v_max, "v_des", self.v_des, f"<= v_max = {self.v_max}")
        require(self.lk_max_heading < math.pi / 2, "lk_max_heading", self.lk_max_heading,
                "< pi/2")


@dataclass(frozen=True)
class HdvConfig:
    """Human driver model: IDM, gap acceptance, lane plan and noise.

    The model and its sources: docs/design.md, "HDV model (ground truth in the simulator)".
    """

    v0_mean: float = 6.5
    """Mean desired speed [m/s]."""
    v0_spread: float = 0.15
    """Per-driver desired speed is uniform in ``v0_mean * (1 +- v0_spread)`` [-]."""
    time_headway: float = 1.5
    """IDM safe time headway ``T`` [s]."""
    min_gap: float = 2.0
    """IDM jam distance ``s0`` (bumper to bumper) [m]."""
    accel: float = 1.5
    """IDM maximum acceleration ``a`` [m/s^2]."""
    decel: float = 2.0
    """IDM comfortable deceleration ``b`` [m/s^2]."""
    delta: float = 4.0
    """IDM acceleration exponent [-]."""
    brake_max: float = 6.0
    """Physical braking limit of a human driver [m/s^2]."""
    crit_gap_min: float = 2.5
    """Per-driver critical gap is uniform in ``[crit_gap_min, crit_gap_max]`` [s]."""
    crit_gap_max: float = 4.5
    """See ``crit_gap_min`` [s]."""
    gap_clear_margin: float = 0.5
    """A priority vehicle must reach a conflict point no sooner than this after the yielding
    driver, at its maximum acceleration (``entry_accel`` entering), has cleared it
    (``hdv.gap_accepted``, and the priority rule ``hdv.keeps_priority``); chosen from
    capacity runs, not measured [s]."""
    entry_accel: float = 2.5
    """Maximum acceleration of a driver entering through an accepted gap, from committing
    until it is on the ring; used alike in its gap acceptance (time to clear) and its
    motion (IDM ``a``), so it does what it planned. Drivers accelerate briskly into a gap:
    our assumption within the 2-3 m/s^2 that passenger cars reach from a standstill in
    normal driving (e.g. Bokare and Maurya 2017, Transp. Res. Procedia 25), not fitted
    [m/s^2]."""
    yield_decel_max: float = 3.5
    """Strongest braking of a circulating driver yielding to a committed vehicle nearer the
    conflict point; one that could not stop at it keeps priority (``hdv.keeps_priority``);
    an assumption below ``brake_max`` [m/s^2]."""
    exit_gap_factor: float = 0.6
    """Critical gap for crossing the outer lane when leaving from the inner lane, as a share
    of the driver's entry critical gap [-]."""
    look_ahead: float = 80.0
    """Distance along the route within which leaders and conflict points are seen [m]."""
    exit_lane_change_prob: float = 0.3
    """Share of inner-lane HDV routes (left turns, U-turns) planned to move to the outer lane
    before leaving [-]."""
    noise_model: str = "lane_specific"
    """``"lane_specific"`` (outer lane noisier), ``"lane_agnostic"`` (both lanes the mean of the
    two multipliers) or ``"none"`` (deterministic IDM)."""
    sigma_accel: float = 0.3
    """Standard deviation of the per-step acceleration noise before multipliers [m/s^2]."""
    sigma_yaw: float = 0.05
    """Standard deviation of the per-step heading-rate noise (which moves the lateral
    offset) before multipliers [rad/s]."""
    lane_mult_inner: tuple[float, ...] = (0.3, 0.5, 0.4, 0.6, 0.2)
    """``M_lane(0)`` diagonal over ``(r, theta, v, phi, l)`` (paper) [-]."""
    lane_mult_outer: tuple[float, ...] = (1.2, 1.5, 1.3, 1.4, 1.8)
    """``M_lane(1)`` diagonal over ``(r, theta, v, phi, l)`` (paper) [-]."""
    exit_gain: float = 1.0
    """Exit amplification ``xi``: the noise is multiplied by ``1 + xi exp(-dtheta^2 /
    (2 sigma_exit^2))`` near each exit [-]."""
    exit_sigma: float = 0.25
    """Angular range ``sigma_exit`` of the exit amplification [rad]."""
    type_shares: tuple[float, ...] = (0.2, 0.6, 0.2)
    """Shares of cautious, normal and aggressive drivers, drawn per HDV (our assumption: the
    20/60/20 split of driving-style clusters; docs/design.md, "Driver types and failure
    modes") [-]."""
    type_v0_factor: tuple[float, ...] = (0.9, 1.0, 1.1)
    """Desired-speed factor of each type, times the driver's drawn desired speed [-]."""
    type_headway_factor: tuple[float, ...] = (1.3, 1.0, 0.7)
    """IDM time-headway factor of each type, times ``time_headway`` [-]."""
    type_crit_gap_shift: tuple[float, ...] = (0.5, 0.0, -0.5)
    """Critical-gap shift of each type, added to the driver's drawn critical gap [s]."""
    reaction_time_min: float = 0.7
    """Per-driver reaction time to a conflicting vehicle (a committed entering or exiting
    vehicle across its path) is uniform in ``[reaction_time_min, reaction_time_max]``
    plus ``reaction_delay``: Green (2000), 0.7 s for an expected event to 1.5 s for a
    surprise [s]."""
    reaction_time_max: float = 1.5
    """See ``reaction_time_min`` [s]."""
    reaction_delay: float = 0.0
    """Extra reaction time added to every driver's (the stress suite's late-reaction
    sweep) [s]."""
    forced_entry_share: float = 0.02
    """Share of HDV drivers who force their entries: they accept any gap of at least
    ``forced_crit_gap`` and do not wait for a clearing margin (our assumption) [-]."""
    forced_crit_gap: float = 1.5
    """Critical headway of a driver who forces entries [s]."""
    careless_lc_share: float = 0.05
    """Share of HDV drivers who change lanes on the ring without checking the rear gap:
    only a vehicle alongside stops them (our assumption) [-]."""
    skip_exit_lc_share: float = 0.05
    """Share of HDV drivers planning to move to the outer lane before leaving who skip the
    move and cut across the outer lane from the inner one without yielding (our
    assumption) [-]."""

    def __post_init__(self) -> None:
        positive(self, "v0_mean", "time_headway", "min_gap", "accel", "decel", "delta",
                 "brake_max", "crit_gap_min", "crit_gap_max", "exit_gap_factor", "look_ahead",
                 "exit_sigma", "forced_crit_gap", "yield_decel_max", "entry_accel")
        require(isinstance(self.gap_clear_margin, (int, float))
                and math.isfinite(self.gap_clear_margin), "gap_clear_margin",
                self.gap_clear_margin, "a finite number")
        require(self.yield_decel_max <= self.brake_max, "yield_decel_max", self.yield_decel_max,
                f"<= brake_max = {self.brake_max}")
        non_negative(self, "v0_spread", "sigma_accel", "sigma_yaw", "exit_gain",
                     "exit_lane_change_prob", "reaction_time_min", "reaction_delay")
        for name in ("forced_entry_share", "careless_lc_share", "skip_exit_lc_share"):
            share = getattr(self, name)
            require(0 <= share <= 1, name, share, "a probability in [0, 1]")
        require(self.reaction_time_min <= self.reaction_time_max, "reaction_time_max",
                self.reaction_time_max, f">= reaction_time_min = {self.reaction_time_min}")
        require(len(self.type_shares) == 3 and all(x >= 0 for x in self.type_shares)
                and abs(sum(self.type_shares) - 1.0) < 1e-9, "type_shares", self.type_shares,
                "3 non-negative shares (cautious, normal, aggressive) summing to 1")
        for name in ("type_v0_factor", "type_headway_factor"):
            value = getattr(self, name)
            require(len(value) == 3 and all(x > 0 for x in value), name, value,
                    "3 positive factors (cautious, normal, aggressive)")
        require(len(self.type_crit_gap_shift) == 3
                and self.crit_gap_min + min(self.type_crit_gap_shift) > 0,
                "type_crit_gap_shift", self.type_crit_gap_shift,
                f"3 shifts [s] (cautious, normal, aggressive) that keep every critical gap "
                f"positive (crit_gap_min = {self.crit_gap_min})")
        require(self.v0_spread < 1, "v0_spread", self.v0_spread, "< 1")
        require(self.exit_lane_change_prob <= 1, "exit_lane_change_prob",
                self.exit_lane_change_prob, "a probability in [0, 1]")
        require(self.crit_gap_min <= self.crit_gap_max, "crit_gap_max", self.crit_gap_max,
                f">= crit_gap_min = {self.crit_gap_min}")
        require(self.noise_model in NOISE_MODELS, "noise_model", self.noise_model,
                f"one of {NOISE_MODELS}")
        for name in ("lane_mult_inner", "lane_mult_outer"):
            value = getattr(self, name)
            require(len(value) == 5 and all(isinstance(x, (int, float)) and x >= 0
                                             for x in value),
                    name, value, "5 non-negative numbers over (r, theta, v, phi, l)")


@dataclass(frozen=True)
class ScenarioConfig:
    """Who is on the road at the start, and for how long (see ``scenarios.py``)."""

    name: str = "case2"
    """Preset name, for records only."""
    n_cav: int = 4
    """Number of CAVs (agents)."""
    n_hdv: int = 4
    """Number of HDVs."""
    hdv_on_ring: int = 0
    """How many of the HDVs start circulating on the ring instead of on an entry lane."""
    cav_on_ring: int = 0
    """How many of the CAVs start circulating on the ring instead of on an entry lane
    (fixed-count presets)."""
    time_limit: float = 60.0
    """Episode length; the env truncates after it [s]."""
    start_dist_min: float = 8.0
    """Smallest start distance before the yield line of a vehicle on an entry lane [m]."""
    start_dist_max: float = 30.0
    """Largest start distance before the yield line [m]."""
    start_speed_min: float = 3.0
    """Smallest start speed [m/s]."""
    start_speed_max: float = 6.0
    """Largest start speed [m/s]."""
    start_spacing: float = 10.0
    """Smallest centre distance between two vehicles starting in the same lane [m]."""
    arrival: str = "distance"
    """How the fixed-count presets time the vehicles that start on an entry lane:
    ``"distance"``, all on the road at ``t = 0``, ``start_dist_min`` to ``start_dist_max``
    before the yield line; ``"meet"``, each timed to meet a circulating vehicle
    (``scenarios.meeting_arrival``): at its start speed it reaches a conflict point of its
    entry when a vehicle on the ring (one circulating at ``t = 0`` or an earlier entering
    one, at its start speed) passes it, give or take ``meet_jitter``; one that can meet
    nobody falls back to ``"distance"``. One whose start would lie beyond the entry lane
    enters at the lane start later (status ``WAITING``)."""
    meet_jitter: float = 0.5
    """``arrival = "meet"``: half-width of the uniform offset of an arrival time from the
    meeting [s]."""
    meet_horizon: float = 12.0
    """``arrival = "meet"``: latest yield-line arrival a meeting is timed for, so that late
    arrivals can still leave within ``time_limit`` [s]."""
    u_turn_prob: float = 0.1
    """Probability of a U-turn route; the other three turns share the rest equally [-]."""
    flow: float = 0.0
    """Demand scenario: arrivals per arm [veh/h]; 0 for the fixed-start presets."""
    cav_share: float = 0.5
    """Demand scenario: share of arrivals that are CAVs [-]."""
    demand_duration: float = 120.0
    """Demand scenario: period over which vehicles arrive [s]."""
    saturated_arms: tuple[int, ...] = ()
    """Capacity scenario: arms (``0 ... 3``) whose two entry lanes are kept saturated: each
    lane always has a vehicle waiting at its start, which enters as soon as the start is
    free (``scenarios.refill_saturated``), so a standing queue forms; empty for none."""
    conflict_flow: float = 0.0
    """Capacity scenario with one saturated arm: Poisson arrivals on the arm upstream of it
    (the previous arm counter-clockwise), all driving straight on or turning left (half
    each, so half on each ring lane) and so passing in front of the saturated entry
    [veh/h]."""

    def __post_init__(self) -> None:
        for name in ("n_cav", "n_hdv", "hdv_on_ring"):
            value = getattr(self, name)
            require(isinstance(value, int) and not isinstance(value, bool) and value >= 0,
                    name, value, "an integer >= 0")
        require(self.hdv_on_ring <= self.n_hdv, "hdv_on_ring", self.hdv_on_ring,
                f"<= n_hdv = {self.n_hdv}")
        require(isinstance(self.cav_on_ring, int) and not isinstance(self.cav_on_ring, bool)
                and 0 <= self.cav_on_ring <= self.n_cav, "cav_on_ring", self.cav_on_ring,
                f"an integer in [0, n_cav = {self.n_cav}]")
        require(self.arrival in ARRIVALS, "arrival", self.arrival, f"one of {ARRIVALS}")
        positive(self, "time_limit", "start_dist_min", "start_dist_max", "start_spacing",
                 "demand_duration", "meet_horizon")
        non_negative(self, "start_speed_min", "start_speed_max", "u_turn_prob", "flow",
                     "cav_share", "meet_jitter")
        require(self.start_dist_min <= self.start_dist_max, "start_dist_max",
                self.start_dist_max, f">= start_dist_min = {self.start_dist_min}")
        require(self.start_speed_min <= self.start_speed_max, "start_speed_max",
                self.start_speed_max, f">= start_speed_min = {self.start_speed_min}")
        require(self.u_turn_prob <= 1, "u_turn_prob", self.u_turn_prob, "a probability")
        require(self.cav_share <= 1, "cav_share", self.cav_share, "a share in [0, 1]")
        non_negative(self, "conflict_flow")
        arms = self.saturated_arms
        require(isinstance(arms, tuple) and all(
            isinstance(a, int) and not isinstance(a, bool) and 0 <= a < 4 for a in arms)
            and len(set(arms)) == len(arms), "saturated_arms", arms,
            "a tuple of distinct arm indices in 0..3")
        if arms:
            require(self.n_cav == 0 and self.n_hdv == 0 and self.flow == 0, "saturated_arms",
                    arms, f"() unless n_cav = n_hdv = flow = 0 (got {self.n_cav}, "
                    f"{self.n_hdv}, {self.flow})")
        require(self.conflict_flow == 0 or len(arms) == 1, "conflict_flow",
                self.conflict_flow, f"0 unless exactly one arm is saturated (saturated_arms = "
                f"{arms})")


PLANNER_VIEWS = ("sensed", "oracle")
"""Values of :attr:`ObservationConfig.planner_view`."""


@dataclass(frozen=True)
class ObservationConfig:
    """Layout of the per-agent observation (see ``observations.py``)."""

    n_neighbors: int = 6
    """Number K of nearest vehicles in each observation."""
    radius: float = 50.0
    """Only vehicles within this centre distance are observed [m]."""
    planner_view: str = "sensed"
    """What planners see of the world (``roundabout_env.boundary``): ``"sensed"``, what the
    CAVs can sense and share, or ``"oracle"``, the true world with every driver's internals
    (only for the ablation that measures what that knowledge is worth)."""
    indicator_reliability: float = 0.18
    """Share of HDV drivers who show their indicator before they leave the ring at the next
    exit [-]. 0.18 is the share of exiting vehicles that signalled at two-lane roundabouts
    in Doha (Qatar), the one roundabout-exit figure we found; naturalistic driving in the US
    gives 0.71-0.75 of turns signalled at intersections (Sullivan et al., Accident Analysis
    and Prevention 74, 2015)."""

    def __post_init__(self) -> None:
        require(isinstance(self.n_neighbors, int) and self.n_neighbors >= 0, "n_neighbors",
                self.n_neighbors, "an integer >= 0")
        positive(self, "radius")
        require(self.planner_view in PLANNER_VIEWS, "planner_view", self.planner_view,
                f"one of {PLANNER_VIEWS}")
        require(0.0 <= self.indicator_reliability <= 1.0, "indicator_reliability",
                self.indicator_reliability, "a probability in [0, 1]")


@dataclass(frozen=True)
class RewardConfig:
    """Which per-agent reward the env returns, and the weights of the interim one."""

    reward_model: str = "paper"
    """``"paper"``: the paper's reward (Sec. III-D) with credit allocation
    (:class:`PaperRewardConfig`, ``rewards.paper_rewards``); ``"interim"``: progress, speed
    tracking, terminal penalties and bonus (``rewards.interim_rewards``, the reward before
    the paper's landed; much cheaper, as it needs no safety assessment)."""

    progress_weight: float = 1.0
    """Reward per ``v_des * dt`` metres of route progress [-]."""
    speed_weight: float = 0.2
    """Weight of ``-((v - v_des) / v_des)^2`` [-]."""
    collision_penalty: float = 10.0
    """Subtracted on a collision [-]."""
    offroad_penalty: float = 10.0
    """Subtracted on leaving the drivable area [-]."""
    exit_bonus: float = 5.0
    """Added when the CAV leaves the map at the end of its route [-]."""

    def __post_init__(self) -> None:
        non_negative(self, "progress_weight", "speed_weight", "collision_penalty",
                     "offroad_penalty", "exit_bonus")
        require(self.reward_model in REWARD_MODELS, "reward_model", self.reward_model,
                f"one of {REWARD_MODELS}")


UNCERTAINTY_MODELS = ("lane_specific", "lane_agnostic", "deterministic")


@dataclass(frozen=True)
class SafetyConfig:
    """Hierarchical safety assessment (paper Sec. III-B, Table II); see ``safety.py``.

    The paper gives the structure and the thresholds; the weights, ``beta``s, ``kappa_v`` and
    ``sigma_v`` are this project's documented choices. The HDV covariance ``Sigma_h`` has no
    parameter here: it is the covariance the world's HDV noise produces (``sigma_accel``,
    ``sigma_yaw``, ``M_lane``, ``(xi, sigma_exit)`` of :class:`HdvConfig`, the IDM and the lane
    keeper; ``safety/prediction.py``).

    Weights: each term reaching its natural extreme reaches the threshold on its own, and the
    terms add. ``w1 = Q_th``, so a pair without relative speed or predicted intrusion is
    violated exactly when ``d < d_safe`` (the paper's safe set, eq. eq5_roundabout);
    ``w2 = Q_th / max R_T`` with ``max R_T = (H_{T+1} - 1) / T = 0.2286`` for ``T = 8`` (a pair
    overlapping over the whole horizon); ``w3_ch = Q_th_ch`` (an HDV certain to come within
    ``d_safe`` within the horizon).
    """

    d_min: float = 2.0
    """Minimum base safe distance ``d_min`` [m]."""
    kappa_v: float = 0.5
    """Velocity scaling ``kappa_v`` of the base safe distance [s]."""
    beta_v: float = 0.5
    """Weight of the velocity adjustment ``alpha_v`` [-]."""
    beta_phi: float = 0.5
    """Weight of the heading adjustment ``alpha_phi`` [-]."""
    beta_l: float = 0.3
    """Weight of the lane-difference adjustment ``alpha_l`` [-]."""
    v_ref: float = 6.0
    """Reference speed normalising ``alpha_v`` [m/s]."""
    zone_radius: float = 5.0
    """A vehicle is in a conflict zone ``Omega`` when its centre is within this distance of a
    merge or crossing point (one zone per point; ``safety.risk``) [m]. About a car length
    plus margin: with 8 m the discs of an arm's four points covered most of the ring, and two
    cars side by side on the ring shared 3 or more zones at 61% of ring positions (14% with
    5 m), so ``alpha_z`` no longer singled out the conflict points."""
    zone_factor: bool = True
    """Apply the interaction-zone factor ``alpha_z`` (conflict discs and the ring area
    ``Omega_int``); ``False``: ``alpha_z = 1`` (the paper's "Baseline", with the other factors
    off, has ``d_safe = d_min``)."""
    parallel_lane_d_safe: float = 0.0
    """``d_safe`` of a pair on parallel lanes: the two vehicles in different lanes of one
    section (both on the ring, or on one arm's entry line, entry arc, exit arc or exit line),
    times the heading factor with the headings relative to the lane (``phi``); no speed,
    lane or zone factor. Applied at each predicted step of ``R_T`` and ``C_ih`` at which the
    prediction has the pair on parallel lanes. 0 (the default, the paper): every pair gets
    the ``d_safe`` of Table II, under which two cars abreast in the two ring lanes (a 2.2 m
    side gap) are always a violation (``docs/design.md``, "Departures from the printed
    paper") [m]."""
    opposite_lane_d_safe: float = 0.0
    """``d_safe`` of a pair on one arm's entry and exit: one vehicle on the arm's entry line or
    entry arc, the other on its exit arc or exit line, in any lanes. The two run side by
    side in opposite directions and their paths never meet (on the default road the centre
    lines of an arm's entry and exit lanes are at least one lane width, 4 m, apart). Times
    the heading factor with ``|phi_i + phi_j|`` (with ``phi`` relative to each one's own
    lane, both turning left closes their gap); no speed, lane or zone factor. Applied like
    ``parallel_lane_d_safe``, at each predicted step at which the prediction has the pair
    there. 0 (the default, the paper): Table II's ``d_safe``, whose heading factor counts
    the opposite headings as a difference of pi (``docs/design.md``, "Departures from the
    printed paper") [m]."""
    w1_cc: float = 0.8
    """C2C weight of ``r_inst`` (``= q_th_cc``; see the class docstring) [-]."""
    w2_cc: float = 3.5
    """C2C weight of ``R_T`` (``~ q_th_cc / 0.2286``) [-]."""
    w1_ch: float = 0.6
    """C2H weight of ``r_inst`` (``= q_th_ch``) [-]."""
    w2_ch: float = 2.6
    """C2H weight of ``R_T`` (``~ q_th_ch / 0.2286``) [-]."""
    w3_ch: float = 0.6
    """C2H weight of ``C_ih`` (``= q_th_ch``) [-]."""
    q_th_cc: float = 0.8
    """C2C threshold ``Q_th_cc`` (paper) [-]."""
    q_th_ch: float = 0.6
    """C2H threshold ``Q_th_ch`` (paper) [-]."""
    beta_c2b: float = 1.0
    """Scale ``beta`` of the C2B penalty ``phi_c2b`` [-]."""
    c2b_min: float = 0.3
    """C2B distance at or under which ``phi_c2b = -inf`` and the node is unsafe [m]. The paper
    uses ``d_min`` here too, but a 1.8 m wide car centred in a 4 m lane has its corners
    1.0-1.1 m from the edge, so ``d_min = 2 m`` would flag every car in its lane."""
    c2b_safe: float = 0.9
    """C2B distance above which ``phi_c2b`` is 0 (the ``d_safe`` of eq. dc2b) [m]."""
    horizon: int = 8
    """Prediction horizon ``T`` of ``R_T`` and ``C_ih`` [steps of dt]."""
    sigma_v: float = 0.2
    """``sigma_v`` of the reachable set ``S_h^t`` (``|p - p_nominal| <= (v_max + sigma_v) t``,
    ``|v| <= v_max + 2 sigma_v``) [m/s]. The covariance itself is the world's noise model
    (``safety.prediction``), with no parameter of its own."""
    uncertainty_model: str = "lane_specific"
    """``"lane_specific"``, ``"lane_agnostic"`` (mean multipliers) or ``"deterministic"``
    (nominal IDM prediction, zero covariance)."""
    ch_samples: int = 7
    """Gauss-Hermite nodes of the deterministic ``C_ih`` quadrature per C2H pair and step
    (``safety.collision``; no Monte Carlo) [-]."""

    def __post_init__(self) -> None:
        positive(self, "d_min", "v_ref", "zone_radius", "q_th_cc", "q_th_ch", "c2b_min",
                 "c2b_safe", "sigma_v")
        non_negative(self, "kappa_v", "beta_v", "beta_phi", "beta_l", "parallel_lane_d_safe",
                     "opposite_lane_d_safe", "w1_cc", "w2_cc", "w1_ch", "w2_ch", "w3_ch",
                     "beta_c2b")
        for name in ("horizon", "ch_samples"):
            value = getattr(self, name)
            require(isinstance(value, int) and not isinstance(value, bool) and value >= 1,
                    name, value, "an integer >= 1")
        require(self.uncertainty_model in UNCERTAINTY_MODELS, "uncertainty_model",
                self.uncertainty_model, f"one of {UNCERTAINTY_MODELS}")
        require(self.c2b_safe > self.c2b_min, "c2b_safe", self.c2b_safe,
                f"> c2b_min = {self.c2b_min}")


@dataclass(frozen=True)
class PaperRewardConfig:
    """Weights of the paper's reward (Sec. III-D), cooperation and credit allocation.

    The paper prints the structure but no values; the defaults are this project's choices,
    scaled so that a CAV driving well (near ``v_des``, centred, smooth, no close pair) earns
    about 0 per step, a C2C pair at its safe distance (``Q_cc`` about 0.5 with the default
    :class:`~roundabout_env.config.SafetyConfig` weights) costs about as much per step as
    standing still (``w_v v_des^2 = 0.72``), and the terminal terms match the interim
    reward's (10 for a crash, 5 for reaching the exit). All rewards are dimensionless.
    """

    w_c2c: float = 1.0
    """``w_c2c``: weight of the summed C2C pair risks ``Q_cc`` of a vehicle [-]."""
    w_c2h: float = 1.0
    """``w_c2h``: weight of the summed C2H pair risks ``Q_ch`` of a vehicle [-]."""
    w_c2b: float = 1.0
    """``w_c2b``: weight of the C2B penalty ``phi_c2b`` (itself in ``[-beta_c2b, 0]`` when
    finite) [-]."""
    c2b_violation_penalty: float = 10.0
    """Finite magnitude standing in for ``phi_c2b = -inf`` (footprint at or under the C2B
    limit), so rewards stay finite: the term is then ``-w_c2b * c2b_violation_penalty`` [-].
    Keep it above ``beta_c2b`` so a violation costs more than any finite ``phi_c2b``."""
    terminal_penalty: float = 10.0
    """Subtracted from ``Q_safety`` in the step a vehicle collides or leaves the road (not
    printed: the paper's MCTS prunes such nodes, but the env terminates the vehicle and a
    learner must see the crash); 0 gives the printed reward [-]."""
    w_v: float = 0.02
    """``w_v``: weight of the speed error ``(v - v_des)^2`` [s^2/m^2]."""
    w_p: float = 0.05
    """``w_p``: weight of the path error ``|p - p_ref|^2 = e^2``, ``e`` the lateral offset from
    the centreline of the current lane of the route [1/m^2]."""
    w_progress: float = 0.0
    """Reward per ``v_des * dt`` metres driven along the route in the step (not printed;
    0 gives the printed ``Q_eff``) [-]."""
    w_a: float = 0.02
    """``w_a``: weight of the squared acceleration ``a^2`` [s^4/m^2]."""
    w_phi: float = 0.2
    """``w_phi``: weight of the squared relative heading rate ``phi_dot^2`` [s^2/rad^2]."""
    w_jerk: float = 0.0
    """Weight of the squared jerk ``((a_t - a_{t-1}) / dt)^2`` (not printed; 0 gives the
    printed ``Q_comfort``) [s^6/m^2]."""
    w_position: float = 0.1
    """``Q_position``: cost per step of circulating in a ring lane other than the one the
    route leaves from (``lane != plan_lane``) [-]."""
    w_trans: float = 0.5
    """``w_trans``: cost of a granted lane change (``|delta|^2 = 1``) [-]."""
    w_exit: float = 5.0
    """``Q_exit``: reward in the step the vehicle leaves at the end of its route [-]."""
    lambda_cav: float = 0.5
    """Cooperation coefficient ``lambda`` of the CAVs (fixed, in ``[0, 1]``): each other
    group member's outcome weighs half the CAV's own. Between selfish (0) and a plain team
    average (1), and above the HDVs' 0.4, since CAVs cooperate by design [-]."""
    lambda_hdv: float = 0.4
    """Cooperation coefficient of HDVs, the paper's estimate for human drivers [-]."""
    w_coalition: float = 1.0
    """Weight of a C2C pair risk in the coalition game: ``w_ij = -w_coalition * Q_cc(i, j)``
    counts when both CAVs are in the coalition (:func:`interaction_matrix`) [-]."""
    distance_floor: float = 1.0
    """``distance_weighted`` credit: distances below this count as this [m]."""
    credit_method: str = "shapley"
    """Default credit allocation: ``"shapley"``, ``"equal"`` or ``"distance_weighted"``."""

    def __post_init__(self) -> None:
        non_negative(self, "w_c2c", "w_c2h", "w_c2b", "terminal_penalty", "w_v", "w_p",
                     "w_progress", "w_a", "w_phi", "w_jerk", "w_position", "w_trans",
                     "w_exit", "lambda_cav", "lambda_hdv", "w_coalition")
        positive(self, "c2b_violation_penalty", "distance_floor")
        for name in ("lambda_cav", "lambda_hdv"):
            value = getattr(self, name)
            require(value <= 1, name, value, "a cooperation coefficient in [0, 1]")
        require(self.credit_method in CREDIT_METHODS, "credit_method", self.credit_method,
                f"one of {CREDIT_METHODS}")

    @cached_property
    def vector(self) -> np.ndarray:
        """The read-only float64 weights the reward kernels index (computed once)."""
        import numpy as np

        out = np.array([self.w_c2c, self.w_c2h, self.w_c2b, self.c2b_violation_penalty,
                        self.terminal_penalty, self.w_v, self.w_p, self.w_progress, self.w_a,
                        self.w_phi, self.w_jerk, self.w_position, self.w_trans, self.w_exit],
                       dtype=np.float64)
        out.setflags(write=False)
        return out


@dataclass(frozen=True)
class Params:
    """Everything that defines a world, grouped by concern."""

    road: RoadConfig = field(default_factory=RoadConfig)
    vehicle: VehicleConfig = field(default_factory=VehicleConfig)
    dynamics: DynamicsConfig = field(default_factory=DynamicsConfig)
    hdv: HdvConfig = field(default_factory=HdvConfig)
    scenario: ScenarioConfig = field(default_factory=ScenarioConfig)
    observation: ObservationConfig = field(default_factory=ObservationConfig)
    reward: RewardConfig = field(default_factory=RewardConfig)
    safety: SafetyConfig = field(default_factory=SafetyConfig)
    paper_reward: PaperRewardConfig = field(default_factory=PaperRewardConfig)

    @cached_property
    def kernel(self) -> np.ndarray:
        """The packed numeric vector the numba kernels read, computed once per instance.

        Hashing the nested config on every step would cost more than the step itself.
        """
        return _kernel_vector(self)

    @cached_property
    def geometry(self) -> Geometry:
        """The road's :class:`~roundabout_env.geometry.Geometry` (computed once)."""
        from roundabout_env.geometry import build_geometry

        return build_geometry(self.road)


# Index of v and phi in the paper's state order (r, theta, v, phi, l).
_V, _PHI = 2, 3


@lru_cache(maxsize=64)
def _kernel_vector(params: Params) -> np.ndarray:
    """Pack ``params`` into the read-only float64 vector ``[N_KP]`` the kernels index.

    The layout (``P_*`` indices, in ``KERNEL_NAMES`` order) is ``kernel_params.py``'s. The
    noise multipliers come from ``M_lane``: acceleration noise uses its ``v`` entry and
    heading-rate noise its ``phi`` entry. Lane-agnostic noise gives both lanes the mean of the
    two lanes' entries.
    """
    import numpy as np

    d, h, veh = params.dynamics, params.hdv, params.vehicle
    m_in, m_out = h.lane_mult_inner, h.lane_mult_outer
    mult = [m_in[_V], m_out[_V], m_in[_PHI], m_out[_PHI]]
    if h.noise_model == "lane_agnostic":
        mv = 0.5 * (m_in[_V] + m_out[_V])
        mp = 0.5 * (m_in[_PHI] + m_out[_PHI])
        mult = [mv, mv, mp, mp]
    values = {
        "dt": d.dt, "v_max": d.v_max, "a_max": d.a_max, "phi_dot_max": d.phi_dot_max,
        "lk_lateral_time": d.lk_lateral_time, "lk_heading_time": d.lk_heading_time,
        "lk_max_heading": d.lk_max_heading, "lk_full_speed": d.lk_full_speed,
        "lc_front_gap": d.lc_front_gap, "lc_rear_gap": d.lc_rear_gap, "length": veh.length,
        "width": veh.width, "time_headway": h.time_headway, "min_gap": h.min_gap,
        "idm_accel": h.accel, "idm_decel": h.decel, "idm_delta": h.delta,
        "brake_max": h.brake_max, "exit_gap_factor": h.exit_gap_factor,
        "look_ahead": h.look_ahead, "noise_mode": NOISE_CODES[h.noise_model],
        "sigma_accel": h.sigma_accel, "sigma_yaw": h.sigma_yaw, "mult_v_inner": mult[0],
        "mult_v_outer": mult[1], "mult_phi_inner": mult[2], "mult_phi_outer": mult[3],
        "exit_gain": h.exit_gain, "exit_sigma": h.exit_sigma,
        "lane_width": params.road.lane_width, "start_spacing": params.scenario.start_spacing,
        "forced_crit_gap": h.forced_crit_gap, "gap_clear_margin": h.gap_clear_margin,
        "yield_decel_max": h.yield_decel_max, "entry_accel": h.entry_accel,
    }
    out = np.array([float(values[name]) for name in KERNEL_NAMES])
    out.setflags(write=False)
    return out


def _field_owner() -> dict[str, str]:
    """Map every config field name to its group.

    Names are unique across groups, so flat overrides are unambiguous.
    """
    owners: dict[str, str] = {}
    for group in fields(Params):
        for f in fields(group.default_factory()):  # type: ignore[misc]
            if f.name in owners:
                raise RuntimeError(f"config field {f.name!r} is in both {owners[f.name]} and "
                                   f"{group.name}: flat overrides would be ambiguous")
            owners[f.name] = group.name
    return owners


_OWNER = _field_owner()


def apply_overrides(params: Params, overrides: dict[str, Any]) -> Params:
    """Return ``params`` with flat ``field=value`` overrides applied to the owning group.

    Args:
        params: the base parameters.
        overrides: flat keyword overrides, e.g. ``{"time_limit": 30, "noise_model": "none"}``.

    Raises:
        ValueError: for an unknown key (naming it) or an invalid value (naming the field).
    """
    grouped: dict[str, dict[str, Any]] = {}
    for key, value in overrides.items():
        if key not in _OWNER:
            raise ValueError(
                f"unknown config key {key!r}; known keys: {', '.join(sorted(_OWNER))}"
            )
        grouped.setdefault(_OWNER[key], {})[key] = value
    changes = {g: replace(getattr(params, g), **kv) for g, kv in grouped.items()}
    return dataclasses.replace(params, **changes)
