"""marl-nav: robot navigation among moving obstacles on a grid, with obstacles as agents."""

import gymnasium

from marl_nav.env import Episode, NavParallelEnv, parallel_env, run_episode
from marl_nav.gym_env import RobotEnv, robot_env
from marl_nav.obstacle_env import ObstacleParallelEnv, obstacle_env
from marl_nav.scenario import Scenario, ScenarioError, list_scenarios, load_scenario

__version__ = "0.1.0"

if "marl_nav/Robot-v0" not in gymnasium.registry:
    gymnasium.register(id="marl_nav/Robot-v0", entry_point="marl_nav.gym_env:RobotEnv")

__all__ = [
    "Episode",
    "NavParallelEnv",
    "ObstacleParallelEnv",
    "RobotEnv",
    "Scenario",
    "ScenarioError",
    "list_scenarios",
    "load_scenario",
    "obstacle_env",
    "parallel_env",
    "robot_env",
    "run_episode",
]
