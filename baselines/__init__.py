"""Baseline planners that act through the same agent API as the MCTS."""
