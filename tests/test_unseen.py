"""The unseen-map suite: its hand-made maps, the frozen generated set and `marl-nav compare --suite unseen`."""

import hashlib
import json

import numpy as np
import pytest

from marl_nav import cli
from marl_nav.evaluation import seeds
from marl_nav.evaluation.seeds import EVAL_SEED_BASE, UNSEEN_SEED_BASE, unseen_seeds
from marl_nav.evaluation.suites import GENERATED, suite_specs, unseen_maps
from marl_nav.scenario import SCENARIO_DIR, list_scenarios, load_scenario, shortest_path_length

# sha256 of the 1000 generated layouts (walls, goal, start, walkers of seeds 3_000_000 + i, in order):
# the set is frozen; a change of the generator or of unseen/generated.toml shows up here
GENERATED_DIGEST = "6d3eb11f5b8165e7af691356bd92a8a39f06e1c9c0c99fe6625631b07c25aa92"


def test_the_hand_made_maps_are_valid_and_say_what_they_test():
    maps = unseen_maps()
    assert len(maps) >= 6 and GENERATED not in maps
    assert set(maps) | {GENERATED} == {n for n in list_scenarios() if n.startswith("unseen/")}
    layouts = set()
    for name in maps:
        s = load_scenario(name)
        text = (SCENARIO_DIR / f"{name}.toml").read_text(encoding="utf-8")
        assert text.startswith(f"# Scenario {name}:") and "# Tests:" in text, name
        assert (s.width, s.height) == (15, 15) and s.generator is None and s.n_obstacles >= 3, name
        assert shortest_path_length(s.walls, s.start, s.goal) is not None
        layouts.add((s.walls.tobytes(), s.start, s.goal))
    assert len(layouts) == len(maps)
    corners = {(0, 0), (14, 14)}
    assert any({load_scenario(n).start, load_scenario(n).goal} != corners for n in maps)  # other tasks too


def test_the_seed_ranges_are_disjoint():
    test = seeds.eval_seeds(seeds.EVAL_SEED_LIMIT)
    validation = seeds.validation_seeds(seeds.VALIDATION_SEED_LIMIT)
    unseen = unseen_seeds()
    assert test.min() == EVAL_SEED_BASE and test.max() < validation.min() == seeds.VALIDATION_SEED_BASE
    assert validation.max() < unseen.min() == UNSEEN_SEED_BASE and len(unseen) == seeds.UNSEEN_LAYOUTS == 1000
    with pytest.raises(ValueError, match="generated set has 1000 layouts"):
        unseen_seeds(1001)
    with pytest.raises(ValueError, match="validation episodes must be >= 1 and <= 1000000"):
        seeds.validation_seeds(seeds.VALIDATION_SEED_LIMIT + 1)


def test_the_generated_set_is_frozen():
    state = load_scenario(GENERATED).initial_state(unseen_seeds())
    digest = hashlib.sha256()
    for array in (state.walls, state.goal, state.robot, state.obstacles):
        digest.update(np.ascontiguousarray(array).tobytes())
    assert digest.hexdigest() == GENERATED_DIGEST
    layouts = {w.tobytes() + o.tobytes() for w, o in zip(state.walls, state.obstacles, strict=True)}
    assert len(layouts) == 1000  # a thousand different layouts (some have no static cell at all)


def test_suite_cells_and_their_seeds():
    specs = suite_specs("unseen", ["astar", "oracle"], episodes=5)
    names = [s.scenario.name for s in specs]
    assert names == [n for n in (load_scenario(m).name for m in unseen_maps()) for _ in range(2)] + ["generated"] * 2
    assert {s.seed_base for s in specs[:-2]} == {EVAL_SEED_BASE} and {s.seed_base for s in specs[-2:]} == {
        UNSEEN_SEED_BASE
    }
    with pytest.raises(ValueError, match="generated set has 1000 layouts"):
        suite_specs("unseen", ["astar"], episodes=1001)
    with pytest.raises(ValueError, match="unknown suite; allowed: unseen"):
        suite_specs("paper", ["astar"], episodes=5)


def test_compare_suite_unseen_writes_one_row_per_map_and_the_generated_set(tmp_path, capsys):
    argv = ["compare", "--suite", "unseen", "--planners", "astar,oracle", "--episodes", "2"]
    assert cli.main([*argv, "--workers", "1", "--quiet", "--out", str(tmp_path)]) == 0
    doc = json.loads((tmp_path / "unseen.json").read_text())
    rows = {(c["scenario"], c["planner"]): c for c in doc["cells"]}
    assert {m for m, _ in rows} == {load_scenario(n).name for n in unseen_maps()} | {"generated"}
    assert rows[("generated", "astar")]["seeds"] == [UNSEEN_SEED_BASE, UNSEEN_SEED_BASE + 1]
    assert rows[("pocket", "oracle")]["seeds"] == [EVAL_SEED_BASE, EVAL_SEED_BASE + 1]
    assert doc["meta"]["suite"] == "unseen" and (tmp_path / "unseen.csv").exists()
    printed = capsys.readouterr().out
    assert "| generated " in printed and "paper" not in printed.split("\n")[0]
    assert cli.main(["compare", "--suite", "unseen", "--scenarios", "A", "--episodes", "2"]) != 0
    assert "--suite and --scenarios: give one" in capsys.readouterr().err
