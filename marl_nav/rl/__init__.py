"""Learning with TorchRL: the native batched envs (the robot's, the obstacles') and the policy pieces around them.

The names below are imported on first use (PEP 562), so `marl_nav.rl.config` and the command
line's parsers load without torch: `marl-nav --help` stays quick.
"""

from __future__ import annotations

import importlib

# public name -> the module that defines it
_EXPORTS = {
    "NavEnv": "marl_nav.rl.env",
    "ObstacleEnv": "marl_nav.rl.obstacle_env",
    "ObstacleMLP": "marl_nav.rl.modules",
    "ObstacleModule": "marl_nav.rl.modules",
    "direct_writes": "marl_nav.rl.modules",
    "load_module": "marl_nav.rl.modules",
    "make_policy": "marl_nav.rl.modules",
    "obstacle_module": "marl_nav.rl.modules",
    "save_obstacle_policy": "marl_nav.rl.modules",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str):
    if name not in _EXPORTS:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(_EXPORTS[name]), name)
    globals()[name] = value  # later look-ups skip this function
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_EXPORTS))
