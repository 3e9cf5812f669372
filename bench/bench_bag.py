"""Bag benchmark: recorder throughput and cost (biped_gait_planner.bag.bench)."""

from biped_gait_planner.bag.bench import run

__all__ = ['run']
