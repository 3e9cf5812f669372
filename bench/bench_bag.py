"""Bag benchmark: recorder throughput, writer cost, recording CPU (see biped_gait_planner.bag.bench)."""

from biped_gait_planner.bag.bench import run

__all__ = ['run']
