"""Counter-based random numbers for the obstacles' exogenous noise.

Every random number an obstacle behaviour may use is a pure function of
(episode key, step, obstacle index, sub-move index). So the noise never depends on what the
robot did, a batch of environments equals the same environments run one by one, and a planner
allowed hindsight (the oracle) can recompute it for any future step.
"""

import numpy as np
from numba import njit

_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_M1 = np.uint64(0xBF58476D1CE4E5B9)
_M2 = np.uint64(0x94D049BB133111EB)
_S30, _S27, _S31, _S40 = np.uint64(30), np.uint64(27), np.uint64(31), np.uint64(40)
_ONE = np.uint64(1)
# Salts the counter so that it is not mixed like the key (key = mix(seed)): without it the value of
# seed a at counter b equalled that of seed b at counter a, and every seed s met mix(0) at counter s.
_COUNTER_SALT = np.uint64(0xD1B54A32D192ED03)
_TO_UNIT = np.float32(2.0**-24)
# The robot's sensor noise draws from streams of its own (salts unlike the obstacle noise's, the
# waypoints' and the mixtures'): it never shifts the obstacles' numbers, so noise cannot change a
# seed's obstacle trajectories.
LIDAR_SALT = np.uint64(0xA0761D6478BD642F)
MAP_SALT = np.uint64(0xE7037ED1A0B428DB)
_LOW24 = np.uint64(0xFFFFFF)


@njit(cache=True)
def mix(x):
    """The SplitMix64 finalizer of one uint64 (wrapping arithmetic)."""
    z = x + _GOLDEN
    z = (z ^ (z >> _S30)) * _M1
    z = (z ^ (z >> _S27)) * _M2
    return z ^ (z >> _S31)


@njit(cache=True, inline="always")  # inlined into the observation kernel, called per obstacle and sub-move
def noise_value(key, step, lane, lanes):
    """Uniform [0, 1) value of one lane (obstacle i, sub-move j: lane = i * k + j) at one step."""
    counter = np.uint64(step) * np.uint64(lanes) + np.uint64(lane) + _ONE
    z = mix(key ^ mix(counter ^ _COUNTER_SALT))
    return np.float32(z >> _S40) * _TO_UNIT


@njit(cache=True, inline="always")
def sensor_draw(key, step, lane, lanes, salt):
    """Two independent uniform draws of one sensor lane (a beam, or a cell x * H + y) at one step,
    from the stream `salt`: (u in [0, 1) on a 2^-24 lattice, v a 24-bit integer)."""
    counter = np.uint64(step) * np.uint64(lanes) + np.uint64(lane) + _ONE
    z = mix(key ^ mix(counter ^ salt))
    return np.float32(z >> _S40) * _TO_UNIT, np.int64(z & _LOW24)


@njit(cache=True, inline="always")
def noise_entry(key, step, present, speed, i, j):
    """Entry (i, j) of one environment's noise (K, k): walker i < `present`, sub-move j < `speed`
    (its own count and k) gets lane i * speed + j of present * speed lanes; the other entries are
    0. So an environment whose scenario draws its walker count and speed per episode gets the
    numbers of a fixed scenario of that count and speed. (The kernels loop over (i, j)
    themselves: a helper filling the whole (K, k) block cost ~25% more in the observation.)"""
    return noise_value(key, step, i * speed + j, present * speed) if i < present and j < speed else np.float32(0.0)


@njit(cache=True)
def _noise_kernel(key, step, present, speed, out):
    for b in range(key.shape[0]):
        for i in range(out.shape[1]):
            for j in range(out.shape[2]):
                out[b, i, j] = noise_entry(key[b], step[b], present[b], speed[b], i, j)


@njit(cache=True)
def _key_kernel(seeds, out):
    for i in range(seeds.shape[0]):
        out[i] = mix(seeds[i])


def seed_to_key(seed) -> np.ndarray:
    """Episode keys (uint64) of integer seeds, elementwise."""
    seeds = np.atleast_1d(np.asarray(seed, dtype=np.int64))
    keys = np.empty(seeds.shape, dtype=np.uint64)
    # one compiled loop: auto-reset computes hundreds of keys per step; the seeds' bits read as
    # uint64 (a view, what astype gives too)
    _key_kernel(seeds.reshape(-1).view(np.uint64), keys.reshape(-1))
    return keys


def obstacle_noise(key: np.ndarray, step: np.ndarray, n_obstacles: int, speed: int, present=None, speeds=None):
    """Uniform [0, 1) noise for every (obstacle, sub-move) of one robot step.

    key: (B,) uint64 episode keys; step: (B,) int step index t (0 for the first step).
    Returns (B, n_obstacles, speed) float32, each a multiple of 2**-24. `present` and `speeds`
    (B,) give each environment's own walker count and k (default: all n_obstacles, `speed`);
    entries beyond them are 0 (`noise_entry`).
    """
    key = np.ascontiguousarray(key, dtype=np.uint64)
    batch = len(key)
    present = np.broadcast_to(np.asarray(n_obstacles if present is None else present, dtype=np.int64), (batch,))
    speeds = np.broadcast_to(np.asarray(speed if speeds is None else speeds, dtype=np.int64), (batch,))
    out = np.empty((batch, n_obstacles, speed), dtype=np.float32)
    _noise_kernel(key, np.ascontiguousarray(step, dtype=np.int64), present, speeds, out)
    return out


@njit(cache=True)
def _key_uniform_kernel(keys, salt, out):
    for i in range(keys.shape[0]):
        out[i] = np.float64(mix(keys[i] ^ mix(salt)) >> _S40) * 2.0**-24


def key_uniform(key: np.ndarray, salt: int) -> np.ndarray:
    """(B,) float64 uniforms in [0, 1), one per episode key: the top 24 bits of
    `mix(key ^ mix(salt))` / 2^24. A stream of its own for each salt (e.g. an obstacle mixture's
    choice of member), unrelated to the obstacle noise."""
    keys = np.ascontiguousarray(np.atleast_1d(key), dtype=np.uint64)
    out = np.empty(keys.shape, dtype=np.float64)
    _key_uniform_kernel(keys, np.uint64(salt), out)
    return out
