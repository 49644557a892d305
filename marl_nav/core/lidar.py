"""The 4-beam LiDAR: cells to the first occupied cell along fixed world directions."""

import numpy as np
from numba import njit

from marl_nav.core.constants import BEAMS


@njit(cache=True, inline="always")  # inlined into the batch kernels: a call per beam cost more than its body
def beam_reading(walls, occupied, x, y, beam, lidar_range):
    """L = min(d, R) / R along one beam from (x, y); d counts cells to the first static obstacle,
    dynamic obstacle (`occupied`) or border cell; 1 when nothing is within R."""
    w, h = walls.shape
    for d in range(1, lidar_range + 1):
        cx, cy = x + d * BEAMS[beam, 0], y + d * BEAMS[beam, 1]
        if cx < 0 or cx >= w or cy < 0 or cy >= h or walls[cx, cy] or occupied[cx, cy]:
            return np.float32(d / lidar_range)
    return np.float32(1.0)


@njit(cache=True, inline="always")
def mark(occupied, cells, b, value):
    """Set environment b's walker cells `cells[b]` of `cells` (B, K, 2) in `occupied` (W, H) to
    `value`. Indexed in full: a per-environment view cost ~5% of the observation kernel."""
    for i in range(cells.shape[1]):
        if cells[b, i, 0] >= 0:  # an absent walker (core.ABSENT, off the grid) occupies nothing
            occupied[cells[b, i, 0], cells[b, i, 1]] = value


@njit(cache=True)
def _lidar_kernel(walls, obstacles, origins, lidar_range, out):
    occupied = np.zeros(walls.shape[1:], dtype=np.bool_)
    for b in range(walls.shape[0]):
        mark(occupied, obstacles, b, True)
        for s in range(origins.shape[1]):
            for beam in range(4):
                out[b, s, beam] = beam_reading(
                    walls[b], occupied, origins[b, s, 0], origins[b, s, 1], beam, lidar_range
                )
        mark(occupied, obstacles, b, False)


def cast_lidar(walls: np.ndarray, obstacles: np.ndarray, origins: np.ndarray, lidar_range: int) -> np.ndarray:
    """LiDAR readings (B, N, 4) float32 of sensors at `origins` (B, N, 2).

    Beams in the order [front +y, back -y, right +x, left -x]; each reads min(d, R) / R with d the
    number of cells to the first occupied cell (static or dynamic obstacle, or the grid border;
    obstacles are opaque) and 1 when nothing is within R. An adjacent obstacle reads 1/R.
    """
    origins = np.ascontiguousarray(origins, dtype=np.int64)
    out = np.empty((*origins.shape[:2], 4), dtype=np.float32)
    _lidar_kernel(walls, np.ascontiguousarray(obstacles, dtype=np.int64), origins, lidar_range, out)
    return out
