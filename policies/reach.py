"""The robot's time-layer reachability against known walker cells: the sweep of `oracle` and `hindsight`.

Cells are flattened, c = x * H + y. The robot's moves are a table `table[a, c]`: the cell action a
leads to from cell c, or -1 when the move is a static collision (off the grid or into a static
obstacle); built from the core's action set by `move_table`. One robot step of the sweep, for S
independent samples of the walkers' future at once (`advance`):

    entered = moves(alive) ;  reached = entered[goal] ;  alive' = entered & ~occupied

where `occupied` holds every cell a walker stands on at an instant the collision reading checks
during that step (`oracle.checked_cells`: after each sub-step 0..k, or 0 and k under "end"). Entering the goal ends the episode
before any walker moves, so it is tested before the occupancy. Each cell of `alive` carries a
bitmask rather than a bool: bit a is set when the robot can stand there having taken action a
first, so one sweep answers "after which first actions is the goal still reachable" for every
action at once (`hindsight`); the oracle uses one bit.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from marl_nav import core


def move_table(walls: np.ndarray, actions: int = 4) -> np.ndarray:
    """(..., A, W * H) int64: the cell each robot action of the `actions` set leads to from each cell
    of the static maps `walls` (..., W, H), -1 for a static collision. Built from the core's move
    rule (`core.move_table`: off the grid, into a wall, a diagonal past a wall; wait leads to its
    own cell), so the planners move exactly as the step does; the goal is a cell like any other."""
    walls = np.asarray(walls, dtype=bool)
    w, h = walls.shape[-2:]
    lead = walls.shape[:-2]
    flat = walls.reshape(-1, w, h)
    params = core.Params(width=w, height=h, n_obstacles=0, actions=actions)
    nowhere = np.full((len(flat), 2), -1, dtype=np.int64)  # no goal: entering it is a move like any other
    cells, outcomes = core.move_table(params, flat, nowhere)  # (B, W, H, A, 2), (B, W, H, A)
    table = np.where(outcomes == core.Outcome.RUNNING, cells[..., 0] * h + cells[..., 1], -1)
    table = np.ascontiguousarray(table.reshape(len(flat), w * h, actions).transpose(0, 2, 1))
    return table.reshape(*lead, actions, w * h)


def has_diagonals(table: np.ndarray, height: int) -> bool:
    """Whether some move of `table` (A, W * H) changes both coordinates (a diagonal action set)."""
    cells = np.arange(table.shape[-1])
    moved = table >= 0
    dx = np.abs(table // height - cells // height)
    dy = np.abs(table % height - cells % height)
    return bool((moved & (dx > 0) & (dy > 0)).any())


@njit(cache=True)
def _distances_kernel(table, goal, dist, queue):
    a_count, n = table.shape
    # predecessors by scanning the table: n * A per BFS level is cheap at the grid sizes we plan on
    dist[goal] = 0
    queue[0] = goal
    head, tail = 0, 1
    while head < tail:
        v = queue[head]
        head += 1
        for c in range(n):
            if dist[c] >= 0:
                continue
            for a in range(a_count):
                if table[a, c] == v:
                    dist[c] = dist[v] + 1
                    queue[tail] = c
                    tail += 1
                    break


def distances_to(table: np.ndarray, goal: int) -> np.ndarray:
    """(W * H,) fewest robot moves from each cell to the flat cell `goal` on the static map; -1: none."""
    dist = np.full(table.shape[1], -1, dtype=np.int64)
    _distances_kernel(table, int(goal), dist, np.empty(table.shape[1], dtype=np.int64))
    return dist


@dataclass(frozen=True)
class RobotMoves:
    """The robot's moves on one static map, for the planners that plan on it (A*, DWA, hindsight)."""

    table: np.ndarray  # (A, W * H) int64, `move_table`
    height: int  # H
    diagonal: bool  # the action set has diagonal moves

    @classmethod
    def on(cls, walls: np.ndarray, actions: int = 4) -> RobotMoves:
        """The moves of the `actions` set (the scenario's `actions`) on `walls` (W, H)."""
        table = move_table(walls, actions)
        return cls(table, walls.shape[1], has_diagonals(table, walls.shape[1]))

    def flat(self, cell) -> int:
        return int(cell[0]) * self.height + int(cell[1])

    def legal(self, cell) -> list[tuple[int, tuple[int, int]]]:
        """(action, new cell) of every action from `cell` that is no static collision, in action order."""
        targets = self.table[:, self.flat(cell)]
        return [(a, (int(c) // self.height, int(c) % self.height)) for a, c in enumerate(targets) if c >= 0]

    def distances(self, goal) -> np.ndarray:
        """(W, H) fewest robot moves from each cell to `goal` on the static map; -1 where unreachable."""
        return distances_to(self.table, self.flat(goal)).reshape(-1, self.height)


@njit(cache=True, inline="always")
def _mark_walkers(occupied, cells, instants, height, value):
    """Set `occupied` (flat cells) to `value` at every walker's cell of the checked `instants`;
    an absent walker (core.ABSENT) holds no cell."""
    for j in instants:
        for i in range(cells.shape[1]):
            if cells[j, i, 0] >= 0:
                occupied[cells[j, i, 0] * height + cells[j, i, 1]] = value


@njit(cache=True, inline="always")
def advance_one(alive, nxt, table, goal, height, cells, instants, split, bits, occupied):
    """`advance` for one sample: alive, nxt (C,) uint16; table (A, C); cells (T, K, 2) the
    walkers' cells of this step, of which the `instants` (J,) are checked; bits: the pending
    bits (int64); occupied: (C,) bool scratch, all False (and left so). Returns (hit, pending):
    the bits that entered the goal, and those still undecided after the step."""
    n = alive.shape[0]
    one = np.int64(1)
    for c in range(n):
        nxt[c] = 0
    if bits == 0:
        return np.int64(0), np.int64(0)
    hit = np.int64(0)
    for c in range(n):
        here = np.int64(alive[c]) & bits
        if here == 0:
            continue
        for a in range(table.shape[0]):
            target = table[a, c]
            if target < 0:
                continue
            carried = (here & (one << a)) if split else here
            if target == goal:
                hit |= carried
            else:
                nxt[target] |= carried
    bits &= ~hit
    _mark_walkers(occupied, cells, instants, height, True)
    live = np.int64(0)
    for c in range(n):
        if occupied[c]:
            nxt[c] = 0
        else:
            nxt[c] &= bits
            live |= np.int64(nxt[c])
    _mark_walkers(occupied, cells, instants, height, False)
    return hit, bits & live


@njit(cache=True, inline="always")
def advance_listed(alive, listed, count, nxt, touched, table, goal, height, cells, instants, split, bits, occupied):
    """`advance_one` on the cells listed as alive: `listed[:count]` holds every cell whose bits in
    `alive` are non-zero (the others are 0), so the step visits those and their targets instead of
    every cell of the grid. `nxt` comes in all 0; on return it holds the next layer, its non-zero
    cells listed in `touched[:returned count]`, and `alive` is all 0 again (ready to be the next
    `nxt`). Returns (hit, pending, next count); the same layers as `advance_one`
    (tests/test_hindsight_compiled.py compares the two sweeps step by step)."""
    one = np.int64(1)
    n_touched = 0
    hit = np.int64(0)
    for r in range(count):
        c = listed[r]
        here = np.int64(alive[c]) & bits
        alive[c] = 0
        if here == 0:
            continue
        for a in range(table.shape[0]):
            target = table[a, c]
            if target < 0:
                continue
            carried = (here & (one << a)) if split else here
            if carried == 0:
                continue
            if target == goal:
                hit |= carried
            else:
                if nxt[target] == 0:
                    touched[n_touched] = target
                    n_touched += 1
                nxt[target] |= carried
    bits &= ~hit
    _mark_walkers(occupied, cells, instants, height, True)
    live = np.int64(0)
    kept = 0
    for r in range(n_touched):
        c = touched[r]
        value = 0 if occupied[c] else np.int64(nxt[c]) & bits
        nxt[c] = value
        if value:
            live |= value
            touched[kept] = c
            kept += 1
    _mark_walkers(occupied, cells, instants, height, False)
    return hit, bits & live, kept


@njit(cache=True)
def advance(alive, tables, goals, layout, height, cells, split, pending, nxt, reached):
    """One robot step of the sweep for S samples; returns how many samples still have pending bits.

    alive: (S, C) uint16, the cells the robot may stand on before the step, each with its bits;
    tables: (L, A, C) the moves of L layouts, goals: (L,) their flat goal cells, layout: (S,) the
    layout of each sample; height: H of the grid (to flatten cells);
    cells: (S, J, K, 2) int64, per sample the walkers' cells at the J instants the collision rule
    checks during this step; split: True on the first step, where action a carries only bit a
    (alive then holds the start cell with every bit); pending: (S,) uint16, in and out, the bits
    still undecided (neither at the goal nor dead); nxt: (S, C) uint16 out, alive after the step;
    reached: (S,) uint16 out, the pending bits that entered the goal in this step.
    A sample's bits leave `pending` when they reach the goal or when no cell carries them.
    """
    occupied = np.zeros(alive.shape[1], dtype=np.bool_)
    instants = np.arange(cells.shape[1])
    running = 0
    for s in range(alive.shape[0]):
        hit, bits = advance_one(
            alive[s], nxt[s], tables[layout[s]], goals[layout[s]], height, cells[s], instants, split,
            np.int64(pending[s]), occupied,
        )  # fmt: skip
        reached[s] = hit
        pending[s] = bits
        if bits:
            running += 1
    return running
