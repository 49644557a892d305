"""Cross-seed aggregates: the score matrices built from cell records, and the numbers rliable gives for them."""

import json

import numpy as np
import pytest
from rliable import library, metrics

from marl_nav.stats import BOOTSTRAP_SEED
from marl_nav.sweep import parse_sweep
from marl_nav.sweep.summary import TAUS, interval_estimates, performance_profiles, score_matrices, write_summary
from marl_nav.sweep.tasks import CELL_RECORD, cell_folder
from tests.sweep.conftest import RESAMPLES

# 8 runs x 2 tasks: the IQM drops the 2 lowest and 2 highest of the 16 scores
KNOWN = np.array([[0.1, 0.9], [0.2, 0.8], [0.3, 0.7], [0.4, 0.6], [0.5, 0.5], [0.0, 1.0], [0.25, 0.75], [0.35, 0.65]])


def test_the_iqm_and_its_intervals_are_rliables():
    middle = np.sort(KNOWN.ravel())[4:12]
    got = interval_estimates({"a": KNOWN, "b": KNOWN[:5] * 0.5})
    assert got["a"]["IQM"]["value"] == pytest.approx(middle.mean())
    assert got["a"]["mean"]["value"] == pytest.approx(KNOWN.mean())
    assert got["a"]["runs"] == 8 and got["a"]["tasks"] == 2
    # rliable itself, with the same resamples, under the same global seed (its bootstrap draws from np.random)
    np.random.seed(BOOTSTRAP_SEED)
    points, intervals = library.get_interval_estimates(
        {"a": KNOWN, "b": KNOWN[:5] * 0.5},
        lambda x: np.array([metrics.aggregate_iqm(x), metrics.aggregate_mean(x)]),
        reps=RESAMPLES,  # the estimates' default in these tests (conftest.py)
    )
    for key in ("a", "b"):
        for i, metric in enumerate(("IQM", "mean")):
            assert got[key][metric]["value"] == points[key][i]
            assert (got[key][metric]["lo"], got[key][metric]["hi"]) == tuple(intervals[key][:, i])
    assert got["a"]["IQM"]["lo"] < got["a"]["IQM"]["value"] < got["a"]["IQM"]["hi"]


def test_the_estimates_are_reproducible_and_leave_numpys_global_generator_alone():
    np.random.seed(7)
    before = np.random.get_state()[1].copy()
    first = interval_estimates({"a": KNOWN})
    assert np.array_equal(np.random.get_state()[1], before)
    assert interval_estimates({"a": KNOWN}) == first
    profiles, bands = performance_profiles({"a": KNOWN})
    # score distribution: fraction of the 16 scores above tau
    for tau in (0.0, 0.3, 0.5, 0.95):
        i = int(np.argmin(abs(TAUS - tau)))
        assert profiles["a"][i] == pytest.approx(np.mean(TAUS[i] < KNOWN))
    assert bands["a"].shape == (2, len(TAUS))


SWEEP = """
[axes]
preset = ["paper", "improved"]
seed = [0, 1, 2]
[evaluation]
planners = ["trained"]
scenarios = ["A", "B"]
episodes = 10
"""


def _fake_records(out, sweep, scores):
    """cell.json records as the workers write them, with given greedy success (A, B) and training success."""
    for cell in sweep.cells:
        a, b, last = scores[(cell.axes["preset"], cell.axes["seed"])]
        rows = [
            {
                "scenario": name,
                "speed": 1,
                "planner": "trained",
                "episodes": 10,
                "successes": round(10 * v),
                "success": v,
            }
            for name, v in (("A", a), ("B", b))
        ]
        record = {
            "identity": {},
            "train": {"episodes": 3, "env_steps": 9, "wall_seconds": 1.0, "success_last_100": last},
            "evaluation": rows,
            "attempts": [{}],
        }
        folder = cell_folder(out, cell)
        folder.mkdir(parents=True)
        (folder / CELL_RECORD).write_text(json.dumps(record))
        (folder / "log.csv").write_text("episode,return,steps,success,collision,timeout,epsilon,mean_loss,env_steps\n")


def test_the_score_matrices_group_cells_by_everything_but_the_seed(tmp_path):
    sweep = parse_sweep(SWEEP)
    scores = {(p, s): (0.1 * s + (p == "paper"), 0.5, 0.2 * s) for p in ("paper", "improved") for s in range(3)}
    scores = {k: (min(a, 1.0), b, c) for k, (a, b, c) in scores.items()}
    _fake_records(tmp_path, sweep, scores)
    from marl_nav.sweep.summary import collect

    records, _ = collect(tmp_path, sweep)
    greedy, training, tasks = score_matrices(sweep, records)
    assert list(greedy) == ["preset=paper", "preset=improved"]
    assert tasks == {"preset=paper": ["A@1x", "B@1x"], "preset=improved": ["A@1x", "B@1x"]}
    np.testing.assert_array_equal(greedy["preset=improved"], [[0.0, 0.5], [0.1, 0.5], [0.2, 0.5]])
    np.testing.assert_array_equal(greedy["preset=paper"][:, 0], [1.0, 1.0, 1.0])
    np.testing.assert_array_equal(training["preset=paper"].ravel(), [0.0, 0.2, 0.4])

    written = write_summary(tmp_path, sweep)
    aggregates = json.loads((tmp_path / "aggregates.json").read_text())
    assert aggregates["resamples"] == RESAMPLES
    assert aggregates["greedy_success"] == json.loads(json.dumps(interval_estimates(greedy)))
    summary = (tmp_path / "summary.md").read_text()
    improved = aggregates["greedy_success"]["preset=improved"]["IQM"]
    line = f"| preset=improved | 3 | A@1x, B@1x | {100 * improved['value']:.1f} [{100 * improved['lo']:.1f}, "
    assert line in summary, summary
    assert "| preset-paper_seed-2 | paper | 2 | 3 | 9 | 40.0 | 100.0 | 50.0 | 1 | 1 |" in summary, summary
    assert {p.name for p in written} >= {"summary.md", "aggregates.json", "performance_profile.png", "aggregates.png"}
