"""docs/env-spec.md stays true: its code runs and its worked examples hold."""

import re
from dataclasses import replace
from pathlib import Path

import numpy as np

from marl_nav import core
from marl_nav.core import SubMove

from .helpers import cells, step1, submoves, world

SPEC = Path(__file__).resolve().parents[2] / "docs" / "env-spec.md"


def test_the_spec_code_runs():
    blocks = re.findall(r"```python\n(.*?)```", SPEC.read_text(encoding="utf-8"), flags=re.S)
    assert blocks
    for block in blocks:
        exec(compile(block, str(SPEC), "exec"), {})


def test_the_first_example_observation():
    params, state = world(
        """
        ...G
        .#..
        .0..
        R...
        """
    )
    robot_obs, obstacle_obs = core.observe(params, state)
    third = np.float32(1 / 3)
    assert robot_obs[0].tolist() == [0.0, 0.0, 0.75, 0.75, 1.0, third, 1.0, third]
    assert obstacle_obs[0, 0, :8].tolist() == [
        0.25,
        0.25,
        third,
        np.float32(2 / 3),
        1.0,
        np.float32(2 / 3),
        -0.25,
        -0.25,
    ]


def test_the_index_order_pictures():
    for before, after in ((".10..", "..10."), (".01..", ".0.1.")):
        params, state = world(before + "\nR...G")
        step1(params, state, core.Action.UP, submoves(params, SubMove.RIGHT, SubMove.RIGHT))
        drawn = ["."] * 5
        for i, (x, _) in enumerate(cells(state)):
            drawn[x] = str(i)
        assert "".join(drawn) == after


def test_the_corner_rule_example():
    expected = {4: ((1, 1), core.Outcome.COLLISION_STATIC), 5: ((0, 2), core.Outcome.RUNNING)}
    expected[6] = ((1, 1), core.Outcome.COLLISION_STATIC)
    for action, (cell, outcome) in expected.items():
        params, state = world("...G\n....\n.R#.\n....", actions=8)
        result = step1(params, state, action)
        assert (tuple(int(v) for v in state.robot[0]), result.outcome[0]) == (cell, outcome)


def test_the_collision_readings_example():
    table = {
        "swept": ([(1, 3), (1, 2), (1, 1), (1, 0)], core.Outcome.COLLISION_DYNAMIC),
        "end": ([(1, 3), (1, 2), (1, 1), (1, 0)], core.Outcome.RUNNING),
        "enter": ([(1, 3), (1, 2), (1, 2), (1, 2)], core.Outcome.RUNNING),
    }
    for reading, (track, outcome) in table.items():
        params, state = world("...G\n.0..\n....\nR...\n....", speed=3, collision=reading)
        d = SubMove.DOWN
        result = step1(params, state, core.Action.RIGHT, submoves(params, [d, d, d]))
        assert [tuple(int(v) for v in c[0]) for c in result.trajectory[0]] == track
        assert result.outcome[0] == outcome


def test_the_local_observation_example():
    params, state = world(
        """
        ...G
        .#..
        .0..
        R...
        """
    )
    params = replace(params, observation="local", sensing_radius=1)
    robot_obs, _ = core.observe(params, state)
    assert robot_obs.shape == (1, 31)
    window, features = core.split_local(params, robot_obs)
    drawn = [np.flipud(layer.T).astype(int).tolist() for layer in window[0]]  # top row first, x left to right
    assert drawn[0] == [[1, 0, 0], [1, 0, 0], [1, 1, 1]]
    assert drawn[1] == drawn[2] == [[0, 0, 1], [0, 0, 0], [0, 0, 0]]
    assert features[0].tolist() == [0.75, 0.75, 0.0, 0.0]
