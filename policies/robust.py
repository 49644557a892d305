"""The `robust` robot planner: greedy actions of the `robust` preset's Q-network over the local map.

It senses what it was trained with, read from the run's `config.json`: the egocentric window of
radius R (static cells, walkers now and one step earlier, the goal field), the goal offset and
position features, the obstacle speed if the run observed it, and its action set (5: with wait).
`scenario_overrides` names those scenario fields; the evaluation harness and the obstacles'
envs give this planner's episodes those settings by themselves, and `reset` refuses a scenario
whose observation layout differs, in one line. By default it loads the shipped run
`policies/checkpoints/robust/` (made by `marl-nav train --preset robust --seed S --out
runs/robust-sS`, docs/training.md), its selected `best_model.pt`.

```python
from marl_nav.policies.robust import RobustPlanner
from marl_nav.scenario import load_scenario

planner = RobustPlanner()                     # the shipped run
planner = RobustPlanner("runs/robust-s0")     # a run directory (config.json + best_model.pt)
scenario = load_scenario("B", **planner.scenario_overrides)
```
"""

from __future__ import annotations

import json
from pathlib import Path

from marl_nav.policies.dqn import CHECKPOINT_DIR, DQNPlanner

DEFAULT_CHECKPOINT = CHECKPOINT_DIR / "robust"
CONFIG = "config.json"
# the scenario fields that make a robot's observation layout and action set
LAYOUT_FIELDS = ("observation", "sensing_radius", "observe_speed", "observe_goal_field", "observe_forecast", "actions")


def run_folder(checkpoint: str | Path) -> Path:
    """The run folder of a checkpoint path: the folder itself, or the folder holding the weights file."""
    path = Path(checkpoint)
    return path if path.is_dir() else path.parent


def trained_layout(checkpoint: str | Path, who: str = "learned planner") -> dict:
    """The observation layout and action set a run was trained with, from its config.json, as
    scenario overrides: {observation, sensing_radius, observe_speed, observe_goal_field,
    observe_forecast, actions}.

    `sensing_radius` 0 (the LiDAR range) is resolved with the training scenario's `lidar_range`.
    Any trainer whose config.json has these field names (TrainConfig's) is read the same way.
    """
    path = run_folder(checkpoint) / CONFIG
    try:
        config = json.loads(path.read_text())
    except FileNotFoundError:
        raise FileNotFoundError(
            f"{who}: {path} not found; the run's config.json says which observation the network reads"
        ) from None
    except json.JSONDecodeError as err:
        raise ValueError(f"{who}: {path} is not valid JSON ({err.msg}, line {err.lineno})") from None
    observation = "diagonals" if config.get("diagonals") else config.get("observation", "paper")
    layout = {"observation": observation, "actions": int(config.get("actions", 4))}
    if observation == "local":
        radius = int(config.get("sensing_radius", 0) or 0)
        if not radius:
            from marl_nav.scenario import load_scenario

            radius = load_scenario(config.get("scenario", "train")).lidar_range
        layout |= {
            "sensing_radius": radius,
            "observe_speed": bool(config.get("observe_speed", False)),
            "observe_goal_field": bool(config.get("observe_goal_field", False)),
            "observe_forecast": bool(config.get("observe_forecast", False)),
        }
    return layout


def scenario_layout(scenario) -> dict:
    """The same fields as `trained_layout`, as a scenario has them (R resolved to the LiDAR range)."""
    layout = {"observation": scenario.observation, "actions": int(scenario.actions)}
    if scenario.observation == "local":
        layout |= {
            "sensing_radius": int(scenario.sensing_radius or scenario.lidar_range),
            "observe_speed": bool(scenario.observe_speed),
            "observe_goal_field": bool(scenario.observe_goal_field),
            "observe_forecast": bool(scenario.observe_forecast),
        }
    return layout


def describe(layout: dict) -> str:
    """`observation local (R 3, goal field, speed), 5 actions`."""
    text = f"observation {layout['observation']}"
    if layout["observation"] == "local":
        extras = [f"R {layout['sensing_radius']}"]
        extras += ["goal field"] if layout["observe_goal_field"] else []
        extras += ["speed"] if layout["observe_speed"] else []
        extras += ["forecast"] if layout.get("observe_forecast") else []
        text += f" ({', '.join(extras)})"
    return f"{text}, {layout['actions']} actions"


class LearnedLayout:
    """Mixin of learned planners that read a trained observation layout: `scenario_overrides`
    (what the harness applies to this planner's episodes) and a one-line refusal of another."""

    name = "learned"
    layout: dict
    checkpoint: Path | None

    @property
    def scenario_overrides(self) -> dict:
        """The scenario fields this planner needs (observation layout and action set)."""
        return dict(self.layout)

    def check_layout(self, scenario) -> None:
        given = scenario_layout(scenario)
        if given != self.layout:
            raise ValueError(
                f"{self.name} planner {self.checkpoint or '<in memory>'}: trained on {describe(self.layout)}, "
                f"the scenario gives {describe(given)}; load the scenario with the planner's scenario_overrides"
            )


class RobustPlanner(LearnedLayout, DQNPlanner):
    """Greedy argmax_a Q(s, a) of a `robust` run's network, on the observation layout it was trained with."""

    name = "robust"

    def __init__(self, checkpoint: str | Path | None = None):
        checkpoint = DEFAULT_CHECKPOINT if checkpoint is None else checkpoint
        self.layout = trained_layout(checkpoint, f"robust planner {checkpoint}")
        super().__init__(checkpoint)

    def reset(self, scenario, state, seed: int) -> None:
        self.check_layout(scenario)
