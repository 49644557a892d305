"""Behaviours shipped with marl-nav: obstacle policies, robot planners and trained checkpoints."""

from marl_nav.policies.obstacles import (
    OBSTACLE_POLICIES,
    Chase,
    LearnedObstacles,
    Mixture,
    ObstaclePolicy,
    RandomWalk,
    Stationary,
    obstacle_policy,
)
from marl_nav.policies.planner import Planner, RandomPlanner

__all__ = [
    "OBSTACLE_POLICIES",
    "Chase",
    "LearnedObstacles",
    "Mixture",
    "ObstaclePolicy",
    "Planner",
    "RandomPlanner",
    "RandomWalk",
    "Stationary",
    "obstacle_policy",
]
