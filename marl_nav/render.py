"""Pictures of a state: ASCII text and RGB arrays (numpy only; matplotlib is for figures)."""

from __future__ import annotations

import numpy as np

from marl_nav.core import State

COLORS = {
    "free": (245, 245, 245),
    "wall": (60, 60, 60),
    "goal": (40, 170, 70),
    "start": (170, 210, 255),
    "robot": (30, 90, 220),
    "obstacle": (220, 60, 40),
    "line": (210, 210, 210),
}


def ansi(state: State, i: int = 0) -> str:
    """Environment i as text: `#` wall, `G` goal, `R` robot, `o` dynamic obstacle, `X` robot hit."""
    walls = state.walls[i]
    w, h = walls.shape
    grid = np.where(walls, "#", ".").astype("<U1")
    gx, gy = state.goal[i]
    grid[gx, gy] = "G"
    for x, y in state.obstacles[i]:
        if x >= 0:  # an absent walker (core.ABSENT) is not drawn
            grid[x, y] = "o"
    rx, ry = state.robot[i]
    grid[rx, ry] = "X" if grid[rx, ry] == "o" else "R"
    rows = ("".join(grid[:, y]) for y in range(h - 1, -1, -1))
    return "\n".join(rows) + f"\nt={int(state.t[i])}"


def rgb_array(state: State, i: int = 0, cell: int = 24, start: tuple[int, int] | None = None) -> np.ndarray:
    """Environment i as an (H*cell, W*cell, 3) uint8 image, y up."""
    walls = state.walls[i]
    w, h = walls.shape
    img = np.empty((w, h, 3), dtype=np.uint8)
    img[:] = COLORS["free"]
    img[walls] = COLORS["wall"]
    if start is not None:
        img[start] = COLORS["start"]
    img[tuple(state.goal[i])] = COLORS["goal"]
    for x, y in state.obstacles[i]:
        if x >= 0:
            img[x, y] = COLORS["obstacle"]
    img[tuple(state.robot[i])] = COLORS["robot"]
    big = img.transpose(1, 0, 2)[::-1].repeat(cell, 0).repeat(cell, 1)
    big[::cell, :] = COLORS["line"]
    big[:, ::cell] = COLORS["line"]
    return np.ascontiguousarray(big)
