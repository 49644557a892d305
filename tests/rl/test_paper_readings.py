"""scripts/paper_readings.py: the fixed-map scenario it writes, and the criteria it reports for a
reading (per-seed counts, the lower-median seed, Fisher's test against the paper, the cache)."""

import importlib.util
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from marl_nav.rl import paper_loop
from marl_nav.rl.config import preset
from marl_nav.scenario import load_scenario
from marl_nav.stats import fisher_exact

SCRIPT = Path(__file__).resolve().parents[2] / "scripts" / "paper_readings.py"


@pytest.fixture(scope="module")
def readings():
    spec = importlib.util.spec_from_file_location("paper_readings", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def reading(room, tmp_path_factory):
    """Three seeds of the paper protocol in lockstep on the 5 x 5 room, a few episodes each."""
    root = tmp_path_factory.mktemp("reading")
    cfg = preset(
        "paper",
        scenario=room,
        episodes=8,
        max_steps=12,
        eps_decay=0.9,
        checkpoint_every=4,
        eval_episodes=0,
        select_every=4,
        select_episodes=4,
        compile=False,
        logger="none",
    )
    paper_loop.run([replace(cfg, seed=s) for s in (0, 1, 2)], [root / f"seed-{s}" for s in (0, 1, 2)], progress=False)
    return root


def test_fixed_map_is_one_train_layout_with_a_tenth_of_walls(readings, tmp_path):
    first = readings.fixed_map(tmp_path / "a.toml")
    second = readings.fixed_map(tmp_path / "b.toml")
    assert first.read_text() == second.read_text()
    scenario = load_scenario(first)
    state = scenario.initial_state([0])
    assert state.walls.shape[1:] == (15, 15)
    assert 0.09 <= state.walls[0].mean() <= 0.11
    assert state.obstacles.shape[1] == load_scenario("train").initial_state([0]).obstacles.shape[1] == 6
    assert "seed 2000002" in first.read_text()


def test_a_reading_reports_the_lower_median_seed_against_the_paper(readings, reading, tmp_path):
    n = 4
    result = readings.evaluate_reading(reading, n, reps=100)  # the bootstrap's 5000 take a minute
    assert result["seeds"] == [0, 1, 2]
    per_seed = result["per_seed"]
    for s in per_seed:
        assert set(s["maps"]) == set("ABCD") and set(s["speeds"]) == {str(k) for k in range(1, 7)}
        assert all(0 <= v <= n for v in [*s["maps"].values(), *s["speeds"].values()])
        assert s["training_episodes"] == 8 and 0 <= s["training_last_100"] <= 8
    means = [np.mean([s["maps"][m] for m in "ABCD"]) for s in per_seed]
    median = per_seed[int(np.argsort(means, kind="stable")[1])]
    assert result["median_seed"] == median["seed"]
    for m, k in zip("ABCD", (10, 10, 10, 9), strict=True):
        assert result["fisher_table1"][m] == fisher_exact(median["maps"][m], n, k, 10)
    assert result["table1_consistent"] == all(p >= 0.05 for p in result["fisher_table1"].values())
    assert result["fisher_training"] == fisher_exact(median["training_last_100"], 100, 94, 100)
    assert all(0.0 <= v <= 1.0 for v in result["astar_beams"].values())
    assert len(result["maps"]["iqm"]) == 5  # A-D and pooled
    every = [readings.criteria(s, n) for s in per_seed]
    for key in ("table1_consistent", "table2_consistent", "training_consistent"):
        assert result["seeds_consistent"][key] == sum(c[key] for c in every)
    text = readings.markdown([result], ["tiny"], n)
    assert text.count("| tiny |") == 3
    assert readings.figure([result], ["tiny"], tmp_path / "r.png").stat().st_size > 0


def test_a_seed_is_played_again_only_when_its_run_or_the_budget_changed(readings, reading, monkeypatch):
    lane = reading / "seed-1"
    first = readings.evaluate_lane(lane, 3)

    def played(*args, **kwargs):
        raise AssertionError("played again")

    monkeypatch.setattr(readings, "success", played)
    assert readings.evaluate_lane(lane, 3) == first  # the cache
    with pytest.raises(AssertionError, match="played again"):
        readings.evaluate_lane(lane, 5)  # another budget


def test_lanes_trained_at_1x_are_retested_under_end_but_not_under_enter(readings, reading):
    lane = reading / "seed-2"
    own = readings.evaluate_lane(lane, 3)
    end = readings.evaluate_lane(lane, 3, "end")
    assert (lane / "readings_eval-end.json").is_file() and (lane / "readings_eval.json").is_file()
    assert end["training_last_100"] == own["training_last_100"]
    assert readings.retested(readings.read_config(lane), "end")["collision"] == "end"
    with pytest.raises(SystemExit, match="trained under 'swept'.*not the lane trained under 'enter'") as err:
        readings.evaluate_lane(lane, 3, "enter")
    assert "\n" not in str(err.value)
