"""Learning with TorchRL: the native batched envs (the robot's, the obstacles') and the policy pieces around them."""

from marl_nav.rl.env import NavEnv
from marl_nav.rl.modules import (
    ObstacleMLP,
    ObstacleModule,
    direct_writes,
    load_module,
    make_policy,
    obstacle_module,
    save_obstacle_policy,
)
from marl_nav.rl.obstacle_env import ObstacleEnv

__all__ = [
    "NavEnv",
    "ObstacleEnv",
    "ObstacleMLP",
    "ObstacleModule",
    "direct_writes",
    "load_module",
    "make_policy",
    "obstacle_module",
    "save_obstacle_policy",
]
