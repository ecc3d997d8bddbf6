"""Evaluation of the planners: simulated missions, belief correction and success rates on real flights."""
