"""Planning: trajectories -> validated waypoints for both arms (IK, load sharing, checks)."""
from .planner import (ARM_CHOICES, DEFAULT_POINTS, Encoded, Plan, encode, joint_move, make_plan,
                      resolve_arms, static_feedforward, waypoint_times)
from .validate import COND_MAX, PlanError, speed_capacity, validate

__all__ = ["ARM_CHOICES", "COND_MAX", "DEFAULT_POINTS", "Encoded", "Plan", "PlanError", "encode",
           "joint_move", "make_plan", "resolve_arms", "speed_capacity", "static_feedforward",
           "validate", "waypoint_times"]
