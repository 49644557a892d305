"""Does a reading of what the paper left unsaid reproduce its results? Cross-seed aggregates of lockstep runs.

A *reading* is one lockstep run directory (`marl-nav train --preset paper --seeds 0-9 --out DIR`)
trained under one choice of the rules the paper does not state (collision rule, training
distribution). For each reading this script evaluates every seed's selected weights
(best_model.pt) greedily on the test maps A-D and on map B at obstacle speeds 1x-6x, on the frozen
test seeds 1 000 000 + i, and reports:

- per seed: last-100 training success (log.csv) and greedy success per map and speed;
- across seeds, through `rliable`: the interquartile mean (IQM) and its stratified-bootstrap 95 %
  interval of last-100 training success and of greedy success on each of A-D (and all four
  pooled as tasks);
- the paper's criteria for the *median seed* (the seed whose mean A-D success is the lower
  median): Fisher's exact test of its counts against Table 1 (10/10, 10/10, 10/10, 9/10) and
  Table 2 (10, 9, 7, 4, 2, 0 of 10), p >= 0.05 everywhere meaning "consistent"; Table 2 also
  needs success falling with speed; and its last-100 training success against the paper's 94/100;
- the `astar-beams` planner (the whole static map, walkers sensed only through the robot's beams:
  the same information as the DQN) on the same maps and seeds.

    python scripts/paper_readings.py fixed-map --out /work/runs/fixed.toml   # the fixed-map reading's scenario
    python scripts/paper_readings.py evaluate DIR [DIR ...] --out results/readings   # summary.md + readings.json
    python scripts/paper_readings.py evaluate DIR --collision end --out results/readings-end   # a 1x "swept" run tested under "end"

At speed 1 the "end" rule checks the same instants as "swept" (s = 0 and s = k = 1), so a run trained
at 1x under one is byte for byte the run trained under the other; `--collision end` tests such a run
under "end" instead of training it again (it refuses any other pair).

Per-seed evaluations are cached in each seed folder (readings_eval.json), so re-running is cheap.
"""

from __future__ import annotations

import argparse
import csv
import hashlib
import json
from pathlib import Path

import numpy as np

from marl_nav.core import Outcome
from marl_nav.evaluation import eval_seeds, run_episodes
from marl_nav.files import atomic_write_text
from marl_nav.policies.dqn import DQNPlanner
from marl_nav.policies.registry import make_planner
from marl_nav.scenario import load_scenario
from marl_nav.stats import fisher_exact

MAPS = ("A", "B", "C", "D")
SPEEDS = (1, 2, 3, 4, 5, 6)
PAPER_TABLE1 = {"A": 10, "B": 10, "C": 10, "D": 9}  # DQL successes of 10
PAPER_TABLE2 = {1: 10, 2: 9, 3: 7, 4: 4, 5: 2, 6: 0}  # map B (ours; the paper does not name it)
PAPER_TRAINING = 94  # successes in the last 100 training episodes


def read_config(lane: Path) -> dict:
    return json.loads((lane / "config.json").read_text())


def retested(lane_cfg: dict, collision: str | None) -> dict:
    """The lane's config tested under `collision` instead of its own rule. Only where training is the
    same under both: "swept" and "end" differ only within a step of k >= 2 sub-moves (a walker
    crossing the robot's cell and leaving it, docs/env-spec.md section 7), so a lane trained at 1x
    under one is, byte for byte, the lane trained under the other."""
    own = lane_cfg.get("collision", "swept")
    if collision is None or collision == own:
        return lane_cfg
    scenario = load_scenario(lane_cfg["scenario"], **lane_cfg.get("scenario_overrides", {}))
    if {own, collision} != {"swept", "end"} or scenario.speed != 1 or scenario.speed_range is not None:
        raise SystemExit(
            f"--collision {collision}: a lane trained under {own!r} on {lane_cfg['scenario']!r} (speed"
            f" {scenario.speed_range or scenario.speed}) is not the lane trained under {collision!r};"
            " only 'swept' and 'end' at speed 1 train alike"
        )
    return lane_cfg | {"collision": collision}


def test_scenario(name: str, lane_cfg: dict, **overrides):
    """A test map under the lane's reading: its collision rule, action set and diagonal sensing."""
    extra = {"collision": lane_cfg.get("collision", "swept"), "actions": lane_cfg.get("actions", 4)}
    extra |= {"diagonals": True} if lane_cfg.get("diagonals") else {}
    return load_scenario(name, **extra, **overrides)


def success(scenario, planner, n: int) -> int:
    return int(np.sum(run_episodes(scenario, planner, eval_seeds(n)).outcome == Outcome.SUCCESS))


def evaluate_lane(lane: Path, n: int, collision: str | None = None) -> dict:
    """One seed's counts (tested under `collision`, default its own rule: `retested`); cached in its
    folder for these `n` episodes, this best_model.pt and log.csv (a run still training, or resumed,
    is evaluated again)."""
    own = read_config(lane)
    cfg = retested(own, collision)  # refuses a rule the lane did not train alike, before any cache is read
    cache = lane / ("readings_eval.json" if cfg is own else f"readings_eval-{cfg['collision']}.json")
    with open(lane / "log.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    weights = hashlib.sha256((lane / "best_model.pt").read_bytes()).hexdigest()
    if cache.is_file():
        cached = json.loads(cache.read_text())
        if (cached.get("episodes"), cached.get("best_model_sha256"), cached.get("training_episodes")) == (
            n,
            weights,
            len(rows),
        ):
            return cached
    planner = DQNPlanner(lane)
    result = {
        "seed": cfg["seed"],
        "episodes": n,
        "training_episodes": len(rows),
        "best_model_sha256": weights,
        "training_last_100": sum(int(r["success"]) for r in rows[-100:]),
        "maps": {m: success(test_scenario(m, cfg), planner, n) for m in MAPS},
        "speeds": {str(k): success(test_scenario("B", cfg, speed=k), planner, n) for k in SPEEDS},
    }
    atomic_write_text(cache, json.dumps(result, indent=2))
    return result


def iqm_intervals(scores: np.ndarray, reps: int = 5000) -> dict:
    """rliable's IQM with stratified-bootstrap 95 % intervals; scores (seeds, tasks) in [0, 1]."""
    from rliable import library as rly
    from rliable import metrics

    def per_task(x: np.ndarray) -> np.ndarray:
        return np.array([metrics.aggregate_iqm(x[:, j]) for j in range(x.shape[1])] + [metrics.aggregate_iqm(x)])

    point, interval = rly.get_interval_estimates(
        {"run": scores}, per_task, reps=reps, random_state=np.random.RandomState(0)
    )
    return {"iqm": point["run"].tolist(), "low": interval["run"][0].tolist(), "high": interval["run"][1].tolist()}


def criteria(seed: dict, n: int) -> dict:
    """The paper's claims for one seed: Fisher p of its counts against Table 1, Table 2 and the
    training success, and whether each is consistent (p >= 0.05 everywhere; Table 2 also falling)."""
    table1 = {m: fisher_exact(seed["maps"][m], n, PAPER_TABLE1[m], 10) for m in MAPS}
    table2 = {str(k): fisher_exact(seed["speeds"][str(k)], n, PAPER_TABLE2[k], 10) for k in SPEEDS}
    falling = all(seed["speeds"][str(a)] >= seed["speeds"][str(b)] for a, b in zip(SPEEDS, SPEEDS[1:], strict=False))
    training = fisher_exact(seed["training_last_100"], 100, PAPER_TRAINING, 100)
    return {
        "fisher_table1": table1,
        "fisher_table2": table2,
        "table2_falling": falling,
        "fisher_training": training,
        "table1_consistent": all(p >= 0.05 for p in table1.values()),
        "table2_consistent": all(p >= 0.05 for p in table2.values()) and falling,
        "training_consistent": training >= 0.05,
    }


def evaluate_reading(run_dir: Path, n: int, reps: int = 5000, collision: str | None = None) -> dict:
    lanes = sorted((d for d in run_dir.iterdir() if (d / "best_model.pt").is_file()), key=lambda d: d.name)
    seeds = [evaluate_lane(lane, n, collision) for lane in lanes]
    maps = np.array([[s["maps"][m] / n for m in MAPS] for s in seeds])
    speeds = np.array([[s["speeds"][str(k)] / n for k in SPEEDS] for s in seeds])
    training = np.array([[s["training_last_100"] / 100] for s in seeds])
    order = np.argsort(maps.mean(1), kind="stable")
    median = seeds[int(order[(len(seeds) - 1) // 2])]
    every = [criteria(s, n) for s in seeds]
    consistent = ("table1_consistent", "table2_consistent", "training_consistent")
    cfg = retested(read_config(lanes[0]), collision)
    astar = make_planner("astar-beams")
    reference = {m: success(test_scenario(m, cfg), astar, n) / n for m in MAPS}
    return {
        "run": str(run_dir),
        "scenario": cfg["scenario"],
        "collision": cfg.get("collision", "swept"),
        "seeds": [s["seed"] for s in seeds],
        "per_seed": seeds,
        "training": iqm_intervals(training, reps),
        "maps": iqm_intervals(maps, reps),
        "speeds": iqm_intervals(speeds, reps),
        "median_seed": median["seed"],
        **criteria(median, n),
        "seeds_consistent": {key: sum(c[key] for c in every) for key in consistent},
        "astar_beams": reference,
    }


def _ci(stats: dict, j: int) -> str:
    return f"{100 * stats['iqm'][j]:.1f} [{100 * stats['low'][j]:.1f}, {100 * stats['high'][j]:.1f}]"


def markdown(readings: list[dict], labels: list[str], n: int) -> str:
    lines = [
        f"IQM over seeds with stratified-bootstrap 95 % intervals (rliable), % success; greedy on {n} test"
        " episodes per map (selected weights).",
        "",
        "| reading | seeds | episodes trained | last-100 training | A | B | C | D | A-D pooled | astar-beams A / B / C / D |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for label, r in zip(labels, readings, strict=True):
        ref = " / ".join(f"{100 * r['astar_beams'][m]:.1f}" for m in MAPS)
        cells = " | ".join(_ci(r["maps"], j) for j in range(5))
        played = sorted(s["training_episodes"] for s in r["per_seed"])
        trained = f"{played[0]}" if played[0] == played[-1] else f"{played[0]}-{played[-1]}"
        lines.append(f"| {label} | {len(r['seeds'])} | {trained} | {_ci(r['training'], 0)} | {cells} | {ref} |")
    lines += [
        "",
        "The paper's criteria for the median seed (Fisher p against the paper's k/10; consistent = p >= 0.05):",
        "",
        "| reading | median seed | Table 1 p: A / B / C / D | Table 1 | Table 2 p: 1x-6x | falling | Table 2 | training p (94/100) | training |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for label, r in zip(labels, readings, strict=True):
        t1 = " / ".join(f"{r['fisher_table1'][m]:.3f}" for m in MAPS)
        t2 = " / ".join(f"{r['fisher_table2'][str(k)]:.3f}" for k in SPEEDS)

        def yes(ok: bool) -> str:
            return "yes" if ok else "**no**"

        lines.append(
            f"| {label} | {r['median_seed']} | {t1} | {yes(r['table1_consistent'])} | {t2} | {yes(r['table2_falling'])}"
            f" | {yes(r['table2_consistent'])} | {r['fisher_training']:.3g} | {yes(r['training_consistent'])} |"
        )
    lines += [
        "",
        "How many seeds meet each claim on their own, and the IQM of map B's success at 1x-6x (the paper: 100 / 90 / 70 / 40 / 20 / 0 %):",
        "",
        "| reading | seeds consistent with Table 1 | with Table 2 | with the training success | B at 1x / 2x / 3x / 4x / 5x / 6x (IQM) |",
        "|---|---|---|---|---|",
    ]
    for label, r in zip(labels, readings, strict=True):
        c, total = r["seeds_consistent"], len(r["seeds"])
        b = " / ".join(f"{100 * v:.1f}" for v in r["speeds"]["iqm"][: len(SPEEDS)])
        lines.append(
            f"| {label} | {c['table1_consistent']} of {total} | {c['table2_consistent']} of {total}"
            f" | {c['training_consistent']} of {total} | {b} |"
        )
    return "\n".join(lines) + "\n"


def figure(readings: list[dict], labels: list[str], path: Path) -> Path:
    """Each reading's IQM and 95 % interval beside the paper's figure: last-100 training success, greedy
    success on A-D pooled, and map B's success at 1x-6x (the IQM per speed)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from marl_nav.plotting import save_figure

    fig, (train_ax, maps_ax, speed_ax) = plt.subplots(1, 3, figsize=(15, 0.45 * len(readings) + 2.4))
    y = np.arange(len(readings))[::-1]
    for ax, key, j, paper, title in (
        (train_ax, "training", 0, PAPER_TRAINING, "last-100 training success"),
        (maps_ax, "maps", len(MAPS), 100 * sum(PAPER_TABLE1.values()) / 40, "greedy success, A-D pooled"),
    ):
        point = np.array([100 * r[key]["iqm"][j] for r in readings])
        low = np.array([100 * r[key]["low"][j] for r in readings])
        high = np.array([100 * r[key]["high"][j] for r in readings])
        ax.errorbar(
            point, y, xerr=[point - low, high - point], fmt="o", color="tab:blue", capsize=3, label="IQM, 95 % CI"
        )
        ax.axvline(paper, color="tab:red", ls="--", label=f"paper ({paper:.1f} %)")
        ax.set(title=title, xlabel="% (IQM over seeds)", xlim=(0, 102), yticks=y, yticklabels=labels)
        ax.legend(loc="lower left", fontsize=8)
    maps_ax.set_yticklabels([])
    colors = {"swept": "tab:blue", "end": "tab:orange", "enter": "tab:green"}  # the rule; the line: the training
    styles = dict.fromkeys(r["scenario"] for r in readings)
    styles = dict(zip(styles, ("-", "--", ":", "-."), strict=False))
    for label, r in zip(labels, readings, strict=True):
        speed = [100 * v for v in r["speeds"]["iqm"][: len(SPEEDS)]]
        style = styles.get(r["scenario"], "-")
        speed_ax.plot(SPEEDS, speed, marker="o", color=colors[r["collision"]], ls=style, label=label)
    speed_ax.plot(SPEEDS, [10 * PAPER_TABLE2[k] for k in SPEEDS], "k--", lw=2, label="paper (Table 2)")
    speed_ax.set(
        title="map B by obstacle speed", xlabel="speed (moves per robot step)", ylabel="% (IQM)", ylim=(0, 102)
    )
    speed_ax.legend(fontsize=7)
    fig.tight_layout()
    path = save_figure(fig, path)
    plt.close(fig)
    return path


def fixed_map(out: Path, first_seed: int = 2_000_000) -> Path:
    """A TOML of one `train` layout: the first validation seed whose wall density is 9-11 % (the
    generator's 0-20 % mid-range), with its 6 walkers at their drawn cells."""
    train = load_scenario("train")
    for seed in range(first_seed, first_seed + 1000):
        state = train.initial_state([seed])
        walls = state.walls[0]
        if 0.09 <= walls.mean() <= 0.11:
            break
    w, h = walls.shape
    obstacles = {tuple(o) for o in state.obstacles[0].tolist()}
    rows = []
    for y in range(h - 1, -1, -1):
        cells = []
        for x in range(w):
            cell = (x, y)
            if cell == tuple(state.goal[0].tolist()):
                cells.append("G")
            elif cell == tuple(state.robot[0].tolist()):
                cells.append("S")
            elif walls[x, y]:
                cells.append("#")
            else:
                cells.append("o" if cell in obstacles else ".")
        rows.append("".join(cells))
    text = (
        f"# One fixed layout of `train` (seed {seed}, {100 * walls.mean():.1f} % walls, 6 random walkers):\n"
        "# the paper's text read as training on one 15 x 15 map, distinct from the test maps A-D.\n"
        'name = "train-fixed"\n'
        f'description = "train layout of seed {seed}: {int(walls.sum())} static cells, 6 random walkers, fixed."\n'
        "max_steps = 200\nlidar_range = 3\n"
        'map = """\n' + "\n".join(rows) + '\n"""\n\n[obstacles]\npolicy = "random_walk"\nspeed = 1\n'
    )
    atomic_write_text(out, text)
    load_scenario(out)  # validates
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = parser.add_subparsers(dest="command", required=True)
    fm = sub.add_parser("fixed-map", help="write the fixed-map reading's training scenario")
    fm.add_argument("--out", type=Path, required=True)
    ev = sub.add_parser("evaluate", help="evaluate lockstep run directories (one per reading)")
    ev.add_argument("runs", nargs="+", type=Path)
    ev.add_argument("--labels", nargs="+", default=None, help="one label per run (default: the folder names)")
    ev.add_argument("--episodes", type=int, default=1000, help="test episodes per map and speed (default 1000)")
    ev.add_argument("--out", type=Path, required=True, help="folder for summary.md and readings.json")
    ev.add_argument(
        "--collision",
        nargs="+",
        choices=("swept", "end", "enter"),
        default=None,
        help="test each run under this rule instead of its own, one per run ('swept' and 'end' only, for runs"
        " trained at speed 1, where the two train alike)",
    )
    args = parser.parse_args(argv)
    if args.command == "fixed-map":
        print(fixed_map(args.out))
        return 0
    labels = args.labels or [r.name for r in args.runs]
    if len(labels) != len(args.runs):
        raise SystemExit(f"--labels: {len(labels)} labels for {len(args.runs)} runs")
    collisions = args.collision or [None] * len(args.runs)
    if len(collisions) != len(args.runs):
        raise SystemExit(f"--collision: {len(collisions)} rules for {len(args.runs)} runs")
    readings = [evaluate_reading(r, args.episodes, collision=c) for r, c in zip(args.runs, collisions, strict=True)]
    args.out.mkdir(parents=True, exist_ok=True)
    atomic_write_text(args.out / "readings.json", json.dumps(dict(zip(labels, readings, strict=True)), indent=2))
    text = markdown(readings, labels, args.episodes)
    atomic_write_text(args.out / "summary.md", text)
    figure(readings, labels, args.out / "readings.png")
    print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
