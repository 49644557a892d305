"""The ppo preset's ablation: one part removed (or the shield added) at a time, a few seeds each, one budget.

```bash
python scripts/ppo_ablation.py run --budget 500000 --seeds 0 1 2 --out runs/ablation   # resumable
python scripts/ppo_ablation.py report runs/ablation --figure docs/img/training/ppo-ablation.png
```

`run` trains every variant x seed not yet in `--out` (`marl-nav train --preset ppo` with the
variant's flags after it, one process at a time; several `run` processes may share `--out`, each
claims a run before starting it) and evaluates its selected weights greedily on `--episodes`
test seeds per cell, as trained and under the play-time shield (`ppo:shield=True`): maps A-D at
1x, B at 3x, and the unseen suite's generated layouts at 1x. A crashed run keeps its claim (`<out>/.claims/NAME`): delete it and the run's
folder to redo it. Each run's cells go to `<out>/<variant>-s<seed>/ablation.json` (written
atomically); `report` prints the Markdown table (mean and every seed per cell) and draws the figure.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

TASK = "n_obstacles=[2,8]"  # the preset's walker count, kept in every variant's overrides
VARIANTS = {  # name -> (what is changed, flags added to `marl-nav train --preset ppo`)
    "full": ("nothing: the preset", []),
    "shield-trained": ("+ trained under the shield", ["--shield"]),
    "no-goal-field": ("the goal field", ["--no-observe-goal-field"]),
    "no-local-map": ("the 7x7 map (3x3 instead)", ["--sensing-radius", "1"]),
    "no-motion": ("the motion channel", ["--blind-channels", "walkers_before"]),
    "no-wait": ("wait", ["--actions", "4"]),
    "fixed-start-goal": (
        "random start and goal",
        ["--scenario-overrides", "speed=[1,6]", TASK, "random_start_goal=false"],
    ),
    "speed-1x": ("variable speed (1x only)", ["--scenario-overrides", "speed=1", TASK, "random_start_goal=true"]),
}
CELLS = ("A", "B", "C", "D", "B 3x", "generated")


def evaluate_run(run: Path, episodes: int) -> dict[str, float]:
    """Greedy success of the run's selected weights on the ablation's cells, as trained ("A") and
    under the play-time shield ("A shielded")."""
    from marl_nav.core import Outcome
    from marl_nav.evaluation.cells import cell_specs, evaluate
    from marl_nav.evaluation.seeds import UNSEEN_SEED_BASE
    from marl_nav.evaluation.suites import GENERATED

    success = {}
    for suffix, shield in (("", False), (" shielded", True)):
        options = {"ppo": {"checkpoint": str(run), "shield": shield}}
        specs = cell_specs(["A", "B", "C", "D"], ["ppo"], [1], options)
        specs += cell_specs(["B"], ["ppo"], [3], options)
        specs += cell_specs([GENERATED], ["ppo"], [1], options, seed_base=UNSEEN_SEED_BASE)
        cells = evaluate(specs, episodes, workers=1, progress=False)
        for name, cell in zip(CELLS, cells, strict=True):
            success[name + suffix] = float(np.mean(cell.episodes.outcome == Outcome.SUCCESS))
    return success


def run(args) -> None:
    from marl_nav.models import CHECKPOINT

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    names = args.variants or list(VARIANTS)
    unknown = sorted(set(names) - set(VARIANTS))
    if unknown:
        raise SystemExit(f"--variants {unknown}: unknown; allowed: {', '.join(VARIANTS)}")
    for seed in args.seeds:
        for name in names:
            folder = out / f"{name}-s{seed}"
            result = folder / "ablation.json"
            if result.is_file():
                continue
            try:  # claimed by one `run` process: several may share --out
                (out / ".claims" / folder.name).mkdir(parents=True)
            except FileExistsError:
                print(f"{folder.name}: claimed by another run (delete {out}/.claims/{folder.name} to redo it)")
                continue
            started = time.time()
            if (folder / CHECKPOINT).is_file():  # an interrupted run: continue it
                cmd = ["marl-nav", "train", "--resume", str(folder)]
            else:
                cmd = ["marl-nav", "train", "--preset", "ppo", "--seed", str(seed), "--out", str(folder)]
                cmd += ["--max-env-steps", str(args.budget), "--eval-episodes", "0", *VARIANTS[name][1]]
            print(f"{name} seed {seed}: {' '.join(cmd)}", flush=True)
            subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL if args.quiet else None)
            cpu = json.loads((folder / "summary.json").read_text()).get("cpu_seconds")
            cells = evaluate_run(folder, args.episodes)
            payload = {
                "variant": name,
                "seed": seed,
                "budget": args.budget,
                "episodes": args.episodes,
                "cells": cells,
                "train_cpu_s": cpu,
                "wall_s": time.time() - started,
                "load": os.getloadavg(),
            }
            tmp = result.with_suffix(".tmp")
            tmp.write_text(json.dumps(payload, indent=1))
            tmp.replace(result)
            print(f"  {name} seed {seed}: " + ", ".join(f"{k} {100 * v:.1f}" for k, v in cells.items()), flush=True)


def collect(folder: Path) -> dict[str, list[dict]]:
    runs: dict[str, list[dict]] = {}
    for path in sorted(folder.glob("*-s*/ablation.json")):
        payload = json.loads(path.read_text())
        runs.setdefault(payload["variant"], []).append(payload)
    return {name: runs[name] for name in VARIANTS if name in runs}


def report(args) -> None:
    runs = collect(Path(args.folder))
    if not runs:
        raise SystemExit(f"{args.folder}: no ablation.json found (run `ppo_ablation.py run --out {args.folder}` first)")
    for suffix in ("", " shielded"):
        print(f"\nplayed {'under the shield' if suffix else 'as trained'}, greedy success % (mean, then each seed):\n")
        print("| variant | seeds | " + " | ".join(CELLS) + " |")
        print("|---|---|" + "---|" * len(CELLS))
        for name, items in runs.items():
            row = []
            for cell in CELLS:
                values = [100 * item["cells"][cell + suffix] for item in items]
                row.append(f"{np.mean(values):.1f} ({' / '.join(f'{v:.0f}' for v in values)})")
            seeds = ", ".join(str(item["seed"]) for item in items)
            print(f"| {name} ({VARIANTS[name][0]}) | {seeds} | " + " | ".join(row) + " |")
    if args.figure:
        figure(runs, Path(args.figure))


def figure(runs: dict[str, list[dict]], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 1, figsize=(11, 7.5), sharex=True)
    width = 0.8 / len(runs)
    budget = next(iter(runs.values()))[0]["budget"]
    for ax, suffix in zip(axes, ("", " shielded"), strict=True):
        for i, (name, items) in enumerate(runs.items()):
            x = np.arange(len(CELLS)) + (i - (len(runs) - 1) / 2) * width
            values = np.array([[100 * item["cells"][cell + suffix] for cell in CELLS] for item in items])
            ax.bar(x, values.mean(0), width, label=name)
            ax.plot(np.repeat(x[None], len(items), 0).ravel(), values.ravel(), "k.", markersize=3)
        ax.set_ylabel("greedy success, %")
        ax.set_ylim(0, 100)
        how = "played under the shield" if suffix else "played as trained"
        ax.set_title(f"ppo preset, one part changed at a time, {budget:,} env steps: {how} (bars: mean, dots: seeds)")
    axes[1].set_xticks(np.arange(len(CELLS)), CELLS)
    axes[1].legend(ncol=4, fontsize=8, loc="upper center", bbox_to_anchor=(0.5, -0.1))
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    print(f"wrote {path}")


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("run", help="train and evaluate the missing variant x seed runs")
    p.add_argument("--out", default="runs/ablation")
    p.add_argument("--budget", type=int, default=500_000, help="env steps per run")
    p.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    p.add_argument("--variants", nargs="+", help=f"default all: {', '.join(VARIANTS)}")
    p.add_argument("--episodes", type=int, default=500, help="test seeds per cell")
    p.add_argument("--quiet", action="store_true", help="no training output (its progress bars go to stderr)")
    p.set_defaults(func=run)
    p = sub.add_parser("report", help="the table and the figure of the finished runs")
    p.add_argument("folder")
    p.add_argument("--figure")
    p.set_defaults(func=report)
    args = parser.parse_args(argv)
    args.func(args)


if __name__ == "__main__":
    sys.exit(main())
