"""Scenario files: every malformed case fails with a one-line message naming the file, the field
or map line, and what is allowed; the shipped scenarios load and grow harder from A to D."""

from __future__ import annotations

import dataclasses
import re
from pathlib import Path

import numpy as np
import pytest

from marl_nav.scenario import (
    SCENARIO_DIR,
    Generator,
    ScenarioError,
    list_scenarios,
    load_scenario,
    parse_scenario,
    reachable,
    shortest_path_length,
)

DOCS = Path(__file__).resolve().parent.parent / "docs" / "scenarios.md"

# A small valid scenario; each case below breaks one thing in it. Top line is y = 4.
TINY = '''# Scenario tiny: a 5 x 5 map for the validation tests.
name = "tiny"
description = "one wall, one walker"
max_steps = 50
lidar_range = 2
map = """
....G
.#...
..o..
.....
S....
"""

[obstacles]
policy = "random_walk"
speed = 1

[rewards]
goal = 10.0
collision = -5.0
'''

MAP = TINY[TINY.index('map = """') : TINY.index('"""\n\n') + 4]

# The same map without 'o', randomized by a generator.
GENERATED = (
    TINY.replace("..o..", ".....") + "\n[generator]\nwall_density = [0.0, 0.2]\nn_obstacles = 2\nclearance = 1\n"
)


def sub(text: str, old: str, new: str) -> str:
    """`text` with `old` (which must occur exactly once) replaced by `new`."""
    assert text.count(old) == 1, f"{old!r} occurs {text.count(old)} times"
    return text.replace(old, new)


def load_error(tmp_path: Path, text: str, **overrides) -> tuple[Path, str]:
    """Write `text` to a file, load it, and return (path, the ScenarioError's message)."""
    path = tmp_path / "bad.toml"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(ScenarioError) as info:
        load_scenario(path, **overrides)
    return path, str(info.value)


def assert_message(message: str, source: str, *parts: str) -> None:
    assert "\n" not in message, f"not one line: {message!r}"
    assert message.startswith((f"{source}: ", f"{source} with override ")), message
    for part in parts:
        assert part in message, f"{part!r} not in {message!r}"


# (case, file text, substrings the message must contain: the field or map line, what is allowed)
CASES = [
    ("bad TOML", sub(TINY, 'name = "tiny"', 'name = "tiny'), ["not valid TOML", "line 2"]),
    (
        "unknown top-level key",
        sub(TINY, "max_steps = 50", "max_steps = 50\ncolour = 3"),
        ["unknown field 'colour'", "allowed:", "description", "generator", "lidar_range", "map", "max_steps"],
    ),
    (
        "unknown key in [obstacles]",
        sub(TINY, "speed = 1", "speed = 1\nsped = 2"),
        [
            "unknown field 'obstacles.sped'",
            "allowed: obstacles.policy, obstacles.speed, obstacles.speed_weights, obstacles.positions",
        ],
    ),
    (
        "unknown key in [rewards]",
        sub(TINY, "goal = 10.0", "goal = 10.0\nbonus = 1.0"),
        ["unknown field 'rewards.bonus'", "allowed: rewards.goal, rewards.collision", "rewards.unchanged"],
    ),
    (
        "unknown key in [generator]",
        sub(GENERATED, "clearance = 1", "clearance = 1\ndensity = 0.1"),
        ["unknown field 'generator.density'", "allowed: generator.wall_density, generator.n_obstacles"],
    ),
    (
        "top-level key under a table",
        TINY + "max_steps = 80\n",
        ["unknown field 'rewards.max_steps'", "move it above the first [table]"],
    ),
    (
        "map under a table",
        sub(sub(TINY, MAP, ""), "[rewards]\n", "[rewards]\n" + MAP),
        ["field 'map' is required (a string)", "found 'rewards.map'", "move it above the first [table]"],
    ),
    ("missing name", sub(TINY, 'name = "tiny"\n', ""), ["field 'name' is required (a string)"]),
    (
        "wrong type: string for integer",
        sub(TINY, "max_steps = 50", 'max_steps = "50"'),
        ["field 'max_steps'", "must be an integer", "got '50'"],
    ),
    (
        "wrong type: boolean for integer",
        sub(TINY, "lidar_range = 2", "lidar_range = true"),
        ["field 'lidar_range'", "must be an integer", "got True"],
    ),
    (
        "wrong type: integer for diagonals",
        sub(TINY, "lidar_range = 2", "lidar_range = 2\ndiagonals = 1"),
        ["field 'diagonals'", "must be true/false", "got 1"],
    ),
    (
        "wrong type: float speed",
        sub(TINY, "speed = 1", "speed = 1.5"),
        ["field 'obstacles.speed'", "must be an integer", "got 1.5"],
    ),
    (
        "wrong type: string reward",
        sub(TINY, "goal = 10.0", 'goal = "ten"'),
        ["field 'rewards.goal'", "must be a number", "got 'ten'"],
    ),
    (
        "wrong type: table as value",
        sub(TINY, "[rewards]\ngoal = 10.0\ncollision = -5.0\n", "").replace(
            "max_steps = 50", "max_steps = 50\nrewards = 3"
        ),
        ["field 'rewards'", "must be a table [rewards]"],
    ),
    (
        "ragged map",
        sub(TINY, "..o..", "..o."),
        ["map line 3", "has 4 cells, line 1 has 5", "every line must have the same length"],
    ),
    (
        "unknown map symbol",
        sub(TINY, "S....", "S.x.."),
        ["map line 5, column 3", "unknown symbol 'x'", "allowed: '.' free, '#' static obstacle, 'S' start, 'G' goal"],
    ),
    ("empty map", re.sub(r'map = """.*?"""', 'map = """\n"""', TINY, flags=re.S), ["field 'map'", "is empty", "'#'"]),
    ("missing start", sub(TINY, "S....", "....."), ["field 'map'", "needs exactly one start 'S', found 0"]),
    (
        "duplicate start",
        sub(TINY, "S....", "S...S"),
        ["field 'map'", "needs exactly one start 'S', found 2 at (0, 0), (4, 0)"],
    ),
    ("missing goal", sub(TINY, "....G", "....."), ["field 'map'", "needs exactly one goal 'G', found 0"]),
    (
        "duplicate goal",
        sub(TINY, "....G", "G...G"),
        ["field 'map'", "needs exactly one goal 'G', found 2 at (0, 4), (4, 4)"],
    ),
    (
        "obstacle on a wall",
        sub(TINY, "speed = 1", "speed = 1\npositions = [[3, 0], [1, 3]]"),
        ["field 'obstacles.positions[1]'", "(1, 3) is on a static obstacle", "starts on a free cell"],
    ),
    (
        "obstacle off the grid",
        sub(TINY, "speed = 1", "speed = 1\npositions = [[5, 0]]"),
        ["field 'obstacles.positions[0]'", "(5, 0) is off the 5 x 5 grid", "allowed x in 0..4, y in 0..4"],
    ),
    (
        "obstacle at a negative cell",
        sub(TINY, "speed = 1", "speed = 1\npositions = [[0, -1]]"),
        ["field 'obstacles.positions[0]'", "(0, -1) is off the 5 x 5 grid"],
    ),
    (
        "obstacle on another obstacle",
        sub(TINY, "speed = 1", "speed = 1\npositions = [[2, 2]]"),
        ["field 'obstacles.positions[0]'", "(2, 2) is taken by", "its own free cell"],
    ),
    (
        "malformed obstacle position",
        sub(TINY, "speed = 1", "speed = 1\npositions = [[1]]"),
        ["field 'obstacles.positions[0]'", "must be [x, y] integers", "got [1]"],
    ),
    (
        "goal unreachable around static obstacles",
        sub(sub(TINY, "...G\n.#...", "...G\n#####"), "..o..", "....o"),
        ["field 'map'", "goal (4, 4) cannot be reached from the start (0, 0)", "leave a path of free cells"],
    ),
    ("speed 0", sub(TINY, "speed = 1", "speed = 0"), ["field 'obstacles.speed'", "integer in 1..16", "got 0"]),
    (
        "speed too large",
        sub(TINY, "speed = 1", "speed = 17"),
        ["field 'obstacles.speed'", "integer in 1..16", "got 17"],
    ),
    ("max_steps 0", sub(TINY, "max_steps = 50", "max_steps = 0"), ["field 'max_steps'", "integer >= 1", "got 0"]),
    ("lidar_range 0", sub(TINY, "lidar_range = 2", "lidar_range = 0"), ["field 'lidar_range'", "integer in 1..5"]),
    (
        "lidar_range beyond the grid",
        sub(TINY, "lidar_range = 2", "lidar_range = 6"),
        ["field 'lidar_range'", "integer in 1..5", "got 6"],
    ),
    (
        "unknown obstacle policy",
        sub(TINY, 'policy = "random_walk"', 'policy = "zigzag"'),
        ["field 'obstacles.policy'", "unknown obstacle policy 'zigzag'", "allowed: chase, random_walk, stationary"],
    ),
    (
        "wall_density 1",
        sub(GENERATED, "wall_density = [0.0, 0.2]", "wall_density = 1.0"),
        ["field 'generator.wall_density'", "0 <= lo <= hi < 1", "got 1.0"],
    ),
    (
        "wall_density above 1",
        sub(GENERATED, "wall_density = [0.0, 0.2]", "wall_density = [0.1, 1.5]"),
        ["field 'generator.wall_density'", "0 <= lo <= hi < 1"],
    ),
    (
        "wall_density reversed",
        sub(GENERATED, "wall_density = [0.0, 0.2]", "wall_density = [0.3, 0.1]"),
        ["field 'generator.wall_density'", "0 <= lo <= hi < 1", "got [0.3, 0.1]"],
    ),
    (
        "wall_density of three numbers",
        sub(GENERATED, "wall_density = [0.0, 0.2]", "wall_density = [0.1, 0.2, 0.3]"),
        ["field 'generator.wall_density'", "a number or [lo, hi]"],
    ),
    (
        "too many generated obstacles",
        sub(GENERATED, "n_obstacles = 2", "n_obstacles = 30"),
        ["field 'generator.n_obstacles'", "must be in 0..11", "got 30"],
    ),
    (
        "generator with fixed obstacles",
        sub(GENERATED, "S....", "S.o.."),
        ["field 'generator'", "places its own obstacles", "remove 'o' and obstacles.positions"],
    ),
]


@pytest.mark.parametrize(("text", "parts"), [c[1:] for c in CASES], ids=[c[0] for c in CASES])
def test_malformed_file(tmp_path, text, parts):
    path, message = load_error(tmp_path, text)
    assert_message(message, str(path), *parts)


def test_tiny_base_files_are_valid(tmp_path):
    """The texts the cases break are themselves valid (so each case fails for its own reason)."""
    tiny = parse_scenario(TINY, "tiny.toml")
    assert (tiny.width, tiny.height, tiny.start, tiny.goal) == (5, 5, (0, 0), (4, 4))
    assert tiny.obstacles == ((2, 2),) and tiny.walls.sum() == 1 and tiny.walls[1, 3]
    generated = parse_scenario(GENERATED, "generated.toml")
    assert generated.generator == Generator(wall_density=(0.0, 0.2), n_obstacles=2, clearance=1)
    with_positions = parse_scenario(sub(TINY, "speed = 1", "speed = 1\npositions = [[3, 0]]"))
    assert with_positions.obstacles == ((2, 2), (3, 0))


def test_parse_scenario_names_its_source():
    with pytest.raises(ScenarioError) as info:
        parse_scenario(sub(TINY, "speed = 1", "speed = 0"), source="my/text")
    assert_message(str(info.value), "my/text", "field 'obstacles.speed'")


# ---------------------------------------------------------------------------------------------
# Overrides, names and files


@pytest.mark.parametrize(
    ("overrides", "parts"),
    [
        ({"speed": 0}, ["with override speed=0", "field 'obstacles.speed'", "integer in 1..16", "got 0"]),
        ({"speed": 99}, ["with override speed=99", "field 'obstacles.speed'", "integer in 1..16"]),
        ({"speed": "2"}, ["with override speed='2'", "field 'obstacles.speed'", "got '2'"]),
        ({"max_steps": 0}, ["with override max_steps=0", "field 'max_steps'", "integer >= 1"]),
        ({"lidar_range": 0}, ["with override lidar_range=0", "field 'lidar_range'", "integer in 1..15"]),
        ({"obstacle_policy": "zigzag"}, ["field 'obstacles.policy'", "allowed: chase, random_walk, stationary"]),
        (
            {"colour": 3},
            ["override 'colour' is unknown", "allowed: actions, collision, diagonals, lidar_noise, lidar_range"],
        ),
        ({"rewards": 3}, ["override 'rewards'", "must be a Rewards or a dict of goal, collision"]),
        ({"actions": 6}, ["with override actions=6", "field 'actions'", "5 (+ wait), 8 (+ the 4 diagonals) or 9"]),
        ({"actions": True}, ["field 'actions'", "got True"]),
        ({"collision": "touch"}, ["field 'collision'", "must be one of 'swept', 'end', 'enter', got 'touch'"]),
        ({"rewards": {"bonus": 1}}, ["unknown field 'rewards.bonus'", "allowed: rewards.goal"]),
    ],
    ids=lambda v: str(v) if isinstance(v, dict) else None,
)
def test_bad_override(overrides, parts):
    with pytest.raises(ScenarioError) as info:
        load_scenario("A", **overrides)
    assert_message(str(info.value), str(SCENARIO_DIR / "A.toml"), *parts)


def test_bad_override_on_a_file(tmp_path):
    path = tmp_path / "tiny.toml"
    path.write_text(TINY, encoding="utf-8")
    assert load_scenario(path, speed=3).speed == 3
    _, message = load_error(tmp_path, TINY, max_steps=-1)
    assert_message(message, str(tmp_path / "bad.toml"), "with override max_steps=-1", "field 'max_steps'")


def test_good_overrides_apply():
    s = load_scenario("A", speed=4, max_steps=30, rewards={"goal": 1.0})
    assert (s.speed, s.max_steps, s.rewards.goal, s.rewards.collision) == (4, 30, 1.0, -5.0)
    assert s.params().speed == 4
    assert load_scenario("A").speed == 1  # the shipped one is untouched


def test_unknown_scenario_name():
    with pytest.raises(ScenarioError) as info:
        load_scenario("Z")
    assert_message(
        str(info.value), "Z", "no such scenario", "shipped: A, B, C, D, train, unseen/corners", "path to a .toml file"
    )


def test_missing_file(tmp_path):
    path = tmp_path / "nope.toml"
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    assert_message(str(info.value), str(path), "file not found", "shipped name (A, B, C, D, train, unseen/corners")


def test_directory_is_not_a_scenario(tmp_path):
    with pytest.raises(ScenarioError) as info:
        load_scenario(tmp_path)
    assert_message(str(info.value), str(tmp_path), "is a directory")


def test_undecodable_file(tmp_path):
    path = tmp_path / "binary.toml"
    path.write_bytes(b"\xff\xfe\x00name")
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    assert_message(str(info.value), str(path), "cannot read")


def test_generator_gives_up_on_a_density_without_paths():
    """A density that leaves no path fails with a message instead of drawing layouts forever."""
    train = load_scenario("train")
    dense = dataclasses.replace(train, generator=Generator(wall_density=(0.97, 0.97), n_obstacles=2, clearance=1))
    with pytest.raises(ScenarioError) as info:
        dense.initial_state([0])
    assert_message(str(info.value), train.source, "field 'generator.wall_density'", "lower the density")


def test_reachable():
    walls = np.zeros((3, 3), dtype=bool)
    assert reachable(walls, (0, 0), (2, 2))
    walls[1, :] = True  # a full column of walls at x = 1
    assert not reachable(walls, (0, 0), (2, 2))
    walls[1, 2] = False  # a gap at the top
    assert reachable(walls, (0, 0), (2, 2))
    diagonal = np.zeros((3, 3), dtype=bool)
    diagonal[1, 0] = diagonal[0, 1] = True  # (0, 0) touches (1, 1) only diagonally: no 4-connected move
    assert not reachable(diagonal, (0, 0), (2, 2))
    assert reachable(diagonal, (2, 2), (1, 1))


def test_shortest_path_length():
    walls = np.zeros((4, 3), dtype=bool)
    assert shortest_path_length(walls, (0, 0), (3, 2)) == 5  # Manhattan distance on an open grid
    assert shortest_path_length(walls, (1, 1), (1, 1)) == 0
    walls[1, 0:2] = True  # a wall from the bottom: go round it through (1, 2)
    assert shortest_path_length(walls, (0, 0), (2, 0)) == 6
    walls[1, 2] = True
    assert shortest_path_length(walls, (0, 0), (2, 0)) is None


# ---------------------------------------------------------------------------------------------
# The shipped scenarios


def test_shipped_scenarios_load():
    names = list_scenarios()
    assert names[:5] == ["A", "B", "C", "D", "train"]
    assert all(name.startswith("unseen/") for name in names[5:])  # the unseen suite: tests/test_unseen.py
    for name in names[:5]:
        s = load_scenario(name)
        assert s.name == name and s.description
        assert (s.width, s.height, s.start, s.goal) == (15, 15, (0, 0), (14, 14))  # the paper's grid
        assert (s.max_steps, s.lidar_range, s.speed) == (200, 3, 1)
        assert reachable(s.walls, s.start, s.goal)
        text = (SCENARIO_DIR / f"{name}.toml").read_text(encoding="utf-8")
        assert text.startswith(f"# Scenario {name}:"), "each file opens with a header saying what it tests"
        assert "Tests:" in text


def test_a_to_d_grow_harder():
    maps = [load_scenario(name) for name in "ABCD"]
    static = [int(s.walls.sum()) for s in maps]
    dynamic = [s.n_obstacles for s in maps]
    assert all(s.generator is None for s in maps)
    assert static == sorted(static) and len(set(static)) == 4, static
    assert dynamic == sorted(dynamic) and len(set(dynamic)) == 4, dynamic


def test_ascii_round_trips():
    """`Scenario.ascii()` is the map as a file draws it: parsing it back gives the same layout."""
    for name in "ABCD":
        s = load_scenario(name)
        again = parse_scenario(f'name = "{name}"\nmap = """\n{s.ascii()}\n"""\n')
        assert np.array_equal(again.walls, s.walls)
        assert (again.start, again.goal, again.obstacles) == (s.start, s.goal, s.obstacles)


def test_train_draws_valid_layouts_per_seed():
    train = load_scenario("train")
    gen = train.generator
    assert gen is not None and gen.n_obstacles == 6
    state = train.initial_state(list(range(20)))
    counts = state.walls.sum(axis=(1, 2))
    free = train.width * train.height
    assert len(set(counts.tolist())) > 5, "layouts differ from seed to seed"
    assert counts.max() <= gen.wall_density[1] * free
    for i in range(20):
        walls = state.walls[i]
        assert reachable(walls, train.start, train.goal)
        cells = [tuple(c) for c in state.obstacles[i].tolist()]
        assert len(set(cells)) == 6 and not any(walls[c] for c in cells)
        assert train.start not in cells and train.goal not in cells
        # the clearance keeps the start's and goal's neighbourhoods free
        assert not walls[0:2, 0:2].any() and not walls[13:15, 13:15].any()
    again = train.initial_state([3])
    assert np.array_equal(again.walls[0], state.walls[3]) and np.array_equal(again.obstacles[0], state.obstacles[3])


def toml_blocks(markdown: str) -> list[str]:
    return re.findall(r"```toml\n(.*?)```", markdown, flags=re.S)


def test_docs_example_scenario_is_valid(tmp_path):
    """The scenario a user is told to copy from docs/scenarios.md loads."""
    blocks = toml_blocks(DOCS.read_text(encoding="utf-8"))
    assert blocks, "docs/scenarios.md has a ```toml example"
    path = tmp_path / "mine.toml"
    path.write_text(blocks[0], encoding="utf-8")
    s = load_scenario(path)
    assert s.name == "mine"
