"""Smoke runs of compare, stress, render and reproduce with tiny episode counts, and their errors."""

import json
import subprocess
import sys

import pytest

from marl_nav.cli import main

PNG, GIF = b"\x89PNG\r\n\x1a\n", b"GIF89a"


def _is_image(path, magic):
    data = path.read_bytes()
    return len(data) > 1000 and data.startswith(magic)


def test_reproduce_writes_a_report_with_the_three_tables(tmp_path):
    from marl_nav.commands.reproduce import default_planners

    out = tmp_path / "rep"
    # the default planners (the shipped learned ones, dwa, astar, oracle) and one more
    planners = (*default_planners(), "random")
    assert {"dqn", "dwa", "astar", "oracle"} <= set(planners)
    cmd = [sys.executable, "-m", "marl_nav.cli", "reproduce", "--policy", "random"]
    cmd += ["--episodes", "3", "--workers", "1", "--speeds", "1-2", "--quiet", "--out", str(out)]
    run = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, run.stderr
    assert f"report: {out / 'report.md'}" in run.stdout
    report = (out / "report.md").read_text()
    assert "## Table 1" in report and "## Table 2" in report and "## Table 3" in report
    for name in "ABCD":
        for planner in planners:
            assert f"| {name}   | {planner} " in report
    assert "| 1x " in report and "| 2x " in report
    assert "10/10" in report  # the paper's numbers stand beside ours
    assert "Oracle bound" in report
    t1 = json.loads((out / "table1.json").read_text())
    assert {(c["scenario"], c["planner"]) for c in t1["cells"]} == {(s, p) for s in "ABCD" for p in planners}
    # the oracle bounds the others on the same seeds
    by = {(c["scenario"], c["planner"]): c for c in t1["cells"]}
    for s in "ABCD":
        for p in ("dqn", "dwa", "astar"):
            assert by[(s, "oracle")]["success"]["k"] >= by[(s, p)]["success"]["k"]
            ratio = by[(s, p)]["oracle_ratio"]["mean"]  # None (JSON null) when no seed was solved by both
            assert ratio is None or ratio <= 1.0
    t2 = json.loads((out / "table2.json").read_text())
    assert sorted({c["speed"] for c in t2["cells"]}) == [1, 2]
    for name in ("environments.png", "trajectories.png", "stress.png"):
        assert _is_image(out / name, PNG), name
        assert f"]({name})" in report  # embedded
    gifs = sorted(out.glob("*.gif"))
    assert len(gifs) == len(planners) and all(_is_image(g, GIF) for g in gifs)
    # Table 3: every planner on every map of the unseen suite and the generated set
    from marl_nav.evaluation.suites import unseen_maps

    t3 = json.loads((out / "table3.json").read_text())
    maps = {name.split("/")[-1] for name in unseen_maps()} | {"generated"}
    assert {c["planner"] for c in t3["cells"]} == set(planners)
    assert {c["scenario"] for c in t3["cells"]} == maps
    for name in ("table1.csv", "table2.csv", "table3.csv"):
        assert (out / name).read_text().startswith("scenario,planner,speed")


def test_compare_and_stress_print_tables(tmp_path, capsys):
    assert main(["compare", "--planners", "random", "--episodes", "4", "--workers", "1", "--quiet",
                 "--scenarios", "A,D", "--out", str(tmp_path)]) == 0  # fmt: skip
    text = capsys.readouterr().out
    assert "| A   | random  | 4 " in text and "| D   | random  | 4 " in text
    assert (tmp_path / "table1.json").exists() and (tmp_path / "table1.csv").exists()
    assert main(["stress", "--planners", "random", "--episodes", "4", "--workers", "1", "--quiet",
                 "--speeds", "1,3", "--out", str(tmp_path)]) == 0  # fmt: skip
    text = capsys.readouterr().out
    assert "| 1x " in text and "| 3x " in text and "| 2x " not in text
    assert _is_image(tmp_path / "stress.png", PNG)


def test_render_writes_each_figure(tmp_path, capsys):
    args = ["render", "--planners", "astar,dwa", "--policy", "oracle", "--scenario", "B", "--out", str(tmp_path)]
    assert main([*args, "--only", "environments"]) == 0
    assert _is_image(tmp_path / "environments.png", PNG)
    assert main([*args, "--only", "trajectories", "--scenarios", "C"]) == 0
    assert _is_image(tmp_path / "trajectories.png", PNG)
    assert main([*args, "--only", "gif", "--seed", "1000007"]) == 0
    assert _is_image(tmp_path / "episode_B_oracle_1000007.gif", GIF)
    assert "success" in capsys.readouterr().out  # the oracle solves B at 1x


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["compare", "--planners", "nosuch"], "unknown policy 'nosuch'; allowed:"),
        (["compare", "--policy", "nosuch"], "'nosuch'; allowed:"),
        (["compare", "--planners", "astar", "--scenarios", "Z"], "Z: no such scenario"),
        (["compare", "--episodes", "0"], "--episodes: must be >= 1"),
        (["stress", "--planners", "astar", "--speeds", "3-1"], "--speeds '3-1'"),
        (["stress", "--planners", "astar", "--speeds", "fast"], "'fast' is not an integer"),
        (["stress", "--planners", "astar", "--speeds", "1-99"], "speeds must be integers in 1..16"),
        (["compare", "--planners", "dwa", "--planner-arg", "dwa"], "must be PLANNER:KEY=VALUE"),
        (["compare", "--planners", "astar", "--planner-arg", "astar:nosuch=1"], "planner 'astar': bad arguments"),
        (["render", "--only", "movie"], "--only: unknown figure 'movie'"),
        (["reproduce", "--train-episodes", "5"], "--train-episodes: only with --train"),
        (["compare", "--planners", "astar", "--checkpoint", "/no/such.pt"], "--checkpoint /no/such.pt: no such file"),
    ],
)
def test_bad_options_give_one_line_errors(argv, message, capsys, tmp_path):
    assert main([*argv, "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and "\n" not in err


def test_compare_with_diagonal_sensing_plays_the_same_episodes(tmp_path, capsys):
    # --diagonals only lengthens the robot's observation: a planner that reads state plays the same episodes
    import json

    base = ["compare", "--planners", "astar", "--episodes", "6", "--workers", "1", "--quiet", "--scenarios", "C"]
    assert main([*base, "--out", str(tmp_path / "plain")]) == 0
    assert main([*base, "--diagonals", "--out", str(tmp_path / "diag")]) == 0
    plain = json.loads((tmp_path / "plain" / "table1.json").read_text())
    diag = json.loads((tmp_path / "diag" / "table1.json").read_text())
    assert diag["meta"]["diagonals"] is True and "diagonals" not in plain["meta"]
    assert diag["episodes"] == plain["episodes"]  # per-episode outcomes and steps, seed for seed
