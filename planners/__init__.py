"""Planners: the common agent API, a registry by name, and the safety-pruned MCTS.

Every planner and baseline of the project is constructible by name with keyword
overrides: ``planners.make("mcts-d8", iterations=100)``; any of them behind the safety shield
as ``planners.make("ppo+shield")`` (``planners.shield``).
"""

from __future__ import annotations

from planners.base import Planner
from planners.registry import is_known, make, names, register

register("idm", "baselines.idm:IdmPlanner")
register("mcts-d8", "planners.mcts:mcts_d8")
register("mcts-d3", "planners.mcts:mcts_d3")
register("mcts-baseline", "planners.mcts:mcts_baseline")
register("mcts", "planners.mcts:MctsPlanner")
register("mcts-d8-belief", "planners.mcts:mcts_d8_belief")
register("mcts-d8-hv", "planners.mcts:mcts_d8_hv")
register("mcts-d8-hv-creep", "planners.mcts:mcts_d8_hv_creep")
register("mcts-d8-cl", "planners.mcts:mcts_d8_cl")
register("mcts-d8-hv-cl", "planners.mcts:mcts_d8_hv_cl")
register("mcts-d8-decoupled", "planners.mcts:mcts_d8_decoupled")
register("mcts-d8-decentralised", "planners.mcts:mcts_d8_decentralised")
for _ms in (5, 10, 20, 50):  # planners.mcts.ANYTIME_BUDGETS_MS
    register(f"mcts-d8-t{_ms}", f"planners.mcts:mcts_d8_t{_ms}")
register("nash", "baselines.nash:NashPlanner")
register("stackelberg", "baselines.stackelberg:StackelbergPlanner")
register("ppo", "baselines.rl:ppo")
register("sac", "baselines.rl:sac")
register("distilled", "baselines.rl:distilled")
register("rllib", "baselines.rllib_policy:rllib")
register("blind-constant", "baselines.blind:blind_constant")
register("blind-throttle", "baselines.blind:blind_throttle")
register("shield", "planners.shield:ShieldPlanner", wrapper=True)


__all__ = ["Planner", "is_known", "make", "names", "register"]
