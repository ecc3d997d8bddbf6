"""Baseline planners: cheapest insertion + 2-opt and the modified Q-learning planner."""
