"""Constants of the grid world: actions, beam directions and episode outcomes."""

from enum import IntEnum

import numpy as np


class Action(IntEnum):
    """Robot actions of the paper's set (eq. 2); the first four of every action set."""

    RIGHT = 0  # (+1, 0)
    LEFT = 1  # (-1, 0)
    UP = 2  # (0, +1)
    DOWN = 3  # (0, -1)


class SubMove(IntEnum):
    """One obstacle sub-move; an obstacle makes `speed` of them per robot step."""

    RIGHT = 0
    LEFT = 1
    UP = 2
    DOWN = 3
    STAY = 4


class Outcome(IntEnum):
    """Why an episode ended (RUNNING while it has not)."""

    RUNNING = 0
    SUCCESS = 1
    COLLISION_STATIC = 2  # walked into a static obstacle
    COLLISION_OFF_GRID = 3  # walked off the grid
    COLLISION_DYNAMIC = 4  # shared a cell with a dynamic obstacle during the step
    TIMEOUT = 5  # truncated at max_steps


COLLISIONS = (Outcome.COLLISION_STATIC, Outcome.COLLISION_OFF_GRID, Outcome.COLLISION_DYNAMIC)

# Every robot move, by name: (dx, dy). An action set lists some of them; an action is an index
# into its set's list (`ACTION_SETS`), so indices 0-3 mean right, left, up, down in every set.
MOVES = {
    "right": (1, 0),
    "left": (-1, 0),
    "up": (0, 1),
    "down": (0, -1),
    "up_right": (1, 1),
    "up_left": (-1, 1),
    "down_right": (1, -1),
    "down_left": (-1, -1),
    "wait": (0, 0),
}
_FOUR = ("right", "left", "up", "down")
_DIAGONAL_MOVES = ("up_right", "up_left", "down_right", "down_left")
ACTION_SETS = {
    4: _FOUR,  # the paper's (default)
    5: (*_FOUR, "wait"),
    8: (*_FOUR, *_DIAGONAL_MOVES),  # the authors' follow-up paper
    9: (*_FOUR, *_DIAGONAL_MOVES, "wait"),
}


def action_names(n: int) -> tuple[str, ...]:
    """Names of the robot actions of the n-action set, by index (n = 4, 5, 8 or 9)."""
    if n not in ACTION_SETS:
        raise ValueError(f"robot action set {n!r} is unknown; allowed: {', '.join(map(str, ACTION_SETS))}")
    return ACTION_SETS[n]


def action_deltas(n: int) -> np.ndarray:
    """(n, 2) int64 cell change (dx, dy) of each robot action of the n-action set (a fresh copy)."""
    action_names(n)  # the one-line error for an unknown set
    return _DELTAS[n].copy()


def describe_actions(n: int) -> str:
    """'0 right, 1 left, 2 up, 3 down' for n = 4, and so on: what error messages list as allowed."""
    return ", ".join(f"{i} {name.replace('_', '-')}" for i, name in enumerate(action_names(n)))


_DELTAS = {n: np.array([MOVES[m] for m in names], dtype=np.int64) for n, names in ACTION_SETS.items()}

# Cell displacement of each robot action of the paper's set / obstacle sub-move, indexed by its value.
ROBOT_DELTAS = _DELTAS[4].copy()
SUBMOVE_DELTAS = np.array([[1, 0], [-1, 0], [0, 1], [0, -1], [0, 0]], dtype=np.int64)
N_ROBOT_ACTIONS = len(ROBOT_DELTAS)  # of the paper's set; `Params.actions` is the scenario's
N_SUBMOVES = len(SUBMOVE_DELTAS)

# How a dynamic collision is read (`Params.collision`, docs/env-spec.md section 7), by kernel code.
COLLISION_READINGS = ("swept", "end", "enter")

# LiDAR beams in world directions, in the paper's order [front, back, right, left].
BEAMS = np.array([[0, 1], [0, -1], [1, 0], [-1, 0]], dtype=np.int64)
BEAM_NAMES = ("front", "back", "right", "left")

# The robot's observation (`Params.observation`, docs/env-spec.md section 10).
OBSERVATIONS = ("paper", "diagonals", "local")
MAX_SPEED = 16  # the largest obstacle speed k; the local observation's speed entry is k / MAX_SPEED

# The cell of an absent walker: a scenario with a walker-count range draws K' <= K walkers per
# episode and parks obstacles K'..K-1 here, off the grid (every sub-move from it is blocked, no
# LiDAR, window or collision sees it, and its observation is all zeros).
ABSENT = (-1, -1)

# The local observation: channels of the (2R+1) x (2R+1) window, then the features (env-spec section 10).
LOCAL_CHANNELS = ("static", "walkers", "walkers_before", "goal_field")  # goal_field: with observe_goal_field
LOCAL_FEATURES = ("goal_dx", "goal_dy", "x", "y", "speed")  # speed: with observe_speed
# with observe_forecast, after those: the walker forecast of the robot's next cells (right, left, up,
# down, its own cell) over this step's k sub-moves (forecast1_*) and over two steps' 2k (forecast2_*)
FORECAST_CELLS = ("right", "left", "up", "down", "here")
FORECAST_OFFSETS = tuple(MOVES["wait" if cell == "here" else cell] for cell in FORECAST_CELLS)  # (dx, dy) each
FORECAST_FEATURES = tuple(f"forecast{h}_{cell}" for h in (1, 2) for cell in FORECAST_CELLS)
