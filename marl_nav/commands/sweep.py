"""`marl-nav sweep`: a grid of trainings and their evaluations, locally or on Ray (docs/sweeps.md).

```
marl-nav sweep docs/examples/sweeps/tiny.toml --out runs/tiny          # local process pool
marl-nav sweep docs/examples/sweeps/presets-speeds.toml --ray auto     # start or join a local Ray
marl-nav sweep SWEEP.toml --out /shared/runs/s --ray HEAD_IP:6379      # an existing Ray cluster
marl-nav sweep SWEEP.toml --dry-run                                    # check the file, list the cells
```

Locally, the paper protocol's cells that differ only in their seed train as one lockstep process
(`marl-nav train --seeds`; `--no-lockstep`: one process per cell). Re-running the same command
skips the finished cells and resumes the others from their last checkpoint. Writes DIR/cells/<cell>/ (each a run folder of `marl-nav train` plus its
evaluation), DIR/references/, DIR/summary.md, DIR/aggregates.json and DIR/figures/.
"""

from __future__ import annotations

from pathlib import Path


def add_parser(subparsers) -> None:
    p = subparsers.add_parser(
        "sweep",
        help="run a grid of trainings and evaluations (local pool or Ray), resumable, with cross-seed aggregates",
        description="Train every cell of a sweep file (presets x seeds x scenarios x speeds x any config field "
        "or scenario override), evaluate each on the frozen test seeds, and write per-cell results and "
        "cross-seed aggregates (interquartile mean, stratified-bootstrap 95%% intervals, performance "
        "profiles; rliable) to DIR/summary.md. Finished cells are skipped on a re-run.",
    )
    p.add_argument("sweep", metavar="SWEEP.toml", help="the sweep file (format: docs/sweeps.md)")
    p.add_argument("--out", default=None, metavar="DIR", help="output folder (default runs/<sweep name>)")
    p.add_argument(
        "--ray",
        default=None,
        metavar="ADDRESS",
        help="run on Ray: 'auto' joins the local Ray or starts one; HOST:PORT joins that cluster "
        '(pip install "marl-nav[ray]")',
    )
    p.add_argument(
        "--workers",
        type=int,
        default=None,
        help="local backend: worker processes (default: the machine's cores / the cells' threads)",
    )
    p.add_argument(
        "--no-lockstep",
        action="store_true",
        help="local backend: one process per cell (default: cells of the paper protocol that differ only in "
        "their seed train together in lockstep, as marl-nav train --seeds does)",
    )
    p.add_argument("--dry-run", action="store_true", help="check the file, list the cells and exit")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def run(args) -> int:
    from marl_nav.commands.compare import command_line
    from marl_nav.sweep import load_sweep, run_sweep

    if args.workers is not None and args.workers < 1:
        raise ValueError(f"--workers: must be >= 1, got {args.workers}")
    sweep = load_sweep(args.sweep)
    out = Path(args.out or f"runs/{sweep.name}")
    if args.dry_run:
        for cell in sweep.cells:
            print(f"cell {cell.name}: " + ", ".join(f"{k}={v!r}" for k, v in cell.axes.items()))
        for ref in sweep.references:
            print(f"reference {ref.name}: planner {ref.planner}, serves {len(ref.cells)} cells")
        if not (args.ray or args.no_lockstep):
            from marl_nav.sweep.backends import cpu_slots, seed_groups

            slots = args.workers or cpu_slots(max(c.config.threads for c in sweep.cells))
            for group in seed_groups(sweep.cells, slots):
                if len(group) > 1:
                    print(f"seed group (one lockstep process): {', '.join(c.name for c in group)}")
        print(f"{len(sweep.cells)} trainings, {len(sweep.references)} references -> {out}")
        return 0
    backend = "ray" if args.ray else "local"
    result = run_sweep(
        sweep,
        out,
        backend=backend,
        address=args.ray or "auto",
        workers=args.workers,
        progress=not args.quiet,
        command=command_line(args),
        lockstep=not args.no_lockstep,
    )
    print(f"ran {len(result.ran)}, skipped {len(result.skipped)} finished, failed {len(result.failed)}")
    for name, message in result.failed.items():
        print(f"  failed: {name}: {message} (traceback in its folder's error.txt)")
    print(f"summary: {result.out / 'summary.md'}")
    return 1 if result.failed else 0
