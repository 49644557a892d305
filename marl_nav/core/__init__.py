"""The pure, batched simulation core: numpy only, no torch, PettingZoo or gymnasium."""

from marl_nav.core.constants import (
    ACTION_SETS,
    BEAM_NAMES,
    BEAMS,
    COLLISION_READINGS,
    COLLISIONS,
    MOVES,
    N_ROBOT_ACTIONS,
    N_SUBMOVES,
    ROBOT_DELTAS,
    SUBMOVE_DELTAS,
    Action,
    Outcome,
    SubMove,
    action_deltas,
    action_names,
    describe_actions,
)
from marl_nav.core.dynamics import StepResult, in_grid, move_obstacles, move_table, robot_move, step
from marl_nav.core.lidar import cast_lidar
from marl_nav.core.observe import DIAGONALS, ROBOT_OBS_DIM, observe, obstacle_obs_dim, robot_obs_dim
from marl_nav.core.rng import obstacle_noise, seed_to_key
from marl_nav.core.waypoints import WAYPOINT_PERIOD, waypoint_offsets, waypoints
from marl_nav.core.world import Params, Rewards, State, assign, concat_states, make_state

__all__ = [
    "ACTION_SETS",
    "BEAMS",
    "BEAM_NAMES",
    "COLLISIONS",
    "COLLISION_READINGS",
    "MOVES",
    "N_ROBOT_ACTIONS",
    "N_SUBMOVES",
    "ROBOT_DELTAS",
    "ROBOT_OBS_DIM",
    "DIAGONALS",
    "SUBMOVE_DELTAS",
    "Action",
    "Outcome",
    "Params",
    "Rewards",
    "State",
    "StepResult",
    "SubMove",
    "WAYPOINT_PERIOD",
    "action_deltas",
    "action_names",
    "assign",
    "cast_lidar",
    "concat_states",
    "describe_actions",
    "in_grid",
    "make_state",
    "move_obstacles",
    "move_table",
    "obstacle_noise",
    "obstacle_obs_dim",
    "robot_obs_dim",
    "observe",
    "robot_move",
    "seed_to_key",
    "step",
    "waypoint_offsets",
    "waypoints",
]
