"""Planners: the common agent API and the safety-pruned MCTS (issue #4)."""
