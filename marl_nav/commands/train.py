"""`marl-nav train`: DQN training of the robot with TorchRL (docs/training.md).

```
marl-nav train --preset paper --seed 0 --out runs/paper-s0     # the paper's protocol
marl-nav train --preset improved --seed 0 --out runs/improved-s0
marl-nav train --resume runs/paper-s0                          # continue a killed run
marl-nav train --preset paper --seeds 0-9 --out runs/paper     # ten seeds in lockstep: runs/paper/seed-S
marl-nav train --preset paper --seeds 0-9 --workers 2 --out runs/paper   # the same, seeds 0-4 and 5-9 on two cores
marl-nav train --resume runs/paper                             # continue every seed of a killed lockstep run
```

Every flag besides --out/--resume/--seeds/--workers/--no-progress is a field of `marl_nav.rl.config.TrainConfig`;
a preset fills the fields not given.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path


def add_parser(subparsers) -> None:
    from marl_nav.rl.config import add_config_arguments

    p = subparsers.add_parser(
        "train",
        help="train the robot's DQN (paper protocol or our improved preset)",
        description="Train the robot's DQN with TorchRL. Writes config.json, log.csv, checkpoint.pt, model.pt, "
        "the paper's Fig. 3 and 4 (PNG) and a greedy evaluation on the test maps into --out.",
    )
    p.add_argument("--out", default=None, help="run directory (default runs/<preset>-s<seed>)")
    p.add_argument(
        "--resume",
        default=None,
        metavar="DIR",
        help="continue the run in DIR from its last checkpoint (its config.json; only --episodes, "
        "--checkpoint-every, --eval-*, --threads, --logger, --figures may change)",
    )
    p.add_argument(
        "--seeds",
        default=None,
        metavar="SPEC",
        help="train several seeds in lockstep in one process (lean loop), e.g. 0-9 or 0,3,5-7; "
        "seed S writes the run folder --out/seed-S",
    )
    p.add_argument(
        "--workers",
        type=int,
        default=1,
        metavar="N",
        help="with --seeds (or --resume of a --seeds run): split the seeds into N groups, each trained in "
        "lockstep in its own process (one core each); a seed's files are the same whatever N (default 1)",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    add_config_arguments(p)
    p.set_defaults(func=run)


def run(args) -> int:
    from marl_nav.models import CHECKPOINT
    from marl_nav.rl.config import config_from_args

    if args.workers < 1:
        raise ValueError(f"--workers {args.workers}: must be at least 1 (processes that share the seeds of --seeds)")
    if args.resume:
        if args.seeds:
            raise ValueError("--resume continues the seeds of its run directory; --seeds is not allowed with it")
        lanes = lane_dirs(Path(args.resume))
        if lanes:
            out = Path(args.resume)
            if args.out and Path(args.out) != out:
                raise ValueError(f"--out {args.out} and --resume {args.resume} name different run directories")
            return _train_seeds(args, out, [_resumed_config(args, d) for d in lanes], lanes, resume=True)
        out = resume_folder(args, CHECKPOINT)
        _refuse_workers(args)
        return _train_one(args, out, _resumed_config(args, out), resume=True)
    cfg = config_from_args(args)
    if args.seeds:
        if args.seed is not None:
            raise ValueError("--seed and --seeds are exclusive: --seeds 0-9 trains seeds 0..9")
        seeds = parse_seeds(args.seeds)
        out = Path(args.out or f"runs/{cfg.preset}")
        dirs = [out / f"{SEED_DIR}{s}" for s in seeds]
        refuse_existing_runs(out, dirs)
        return _train_seeds(args, out, [replace(cfg, seed=s) for s in seeds], dirs, resume=False)
    out = Path(args.out or f"runs/{cfg.preset}-s{cfg.seed}")
    _refuse_workers(args)
    refuse_existing_runs(out, [out])
    return _train_one(args, out, cfg, resume=False)


def _refuse_workers(args) -> None:
    if args.workers > 1:
        raise ValueError(f"--workers {args.workers}: splits the seeds of --seeds over processes; a single run uses one")


def refuse_existing_runs(out: Path, dirs: list[Path]) -> None:
    """A fresh run never writes over another: a folder holding a checkpoint is refused in one line."""
    from marl_nav.models import CHECKPOINT

    taken = [d for d in dirs if (d / CHECKPOINT).is_file()]
    if taken:
        raise ValueError(
            f"{taken[0]}: already holds a run ({CHECKPOINT}); continue it with --resume {out},"
            " or train into another --out"
        )


SEED_DIR = "seed-"  # the lane folders of a lockstep run: DIR/seed-S


def parse_seeds(spec: str) -> list[int]:
    """'0-9' -> [0..9]; '0,3,5-7' -> [0, 3, 5, 6, 7] (distinct, in the order given)."""
    seeds: list[int] = []
    for part in spec.split(","):
        try:
            lo, _, hi = part.strip().partition("-")
            first, last = int(lo), int(hi or lo)
        except ValueError:
            raise ValueError(f"--seeds {spec!r}: {part!r} is not a seed or a range a-b of seeds") from None
        if first < 0 or last < first:
            raise ValueError(f"--seeds {spec!r}: {part!r} must be a seed >= 0 or a range a-b with a <= b")
        seeds += [s for s in range(first, last + 1) if s not in seeds]
    return seeds


def lane_dirs(out: Path) -> list[Path]:
    """The lane folders of a lockstep run directory (empty for a single run's folder)."""
    from marl_nav.models import CHECKPOINT

    if (out / CHECKPOINT).is_file() or not out.is_dir():
        return []
    lanes = [d for d in out.iterdir() if d.name.startswith(SEED_DIR) and (d / "config.json").is_file()]
    return sorted(lanes, key=lambda d: int(d.name[len(SEED_DIR) :]) if d.name[len(SEED_DIR) :].isdigit() else -1)


def _resumed_config(args, out: Path):
    from marl_nav.models import CHECKPOINT
    from marl_nav.rl.config import TrainConfig, config_from_args

    if not (out / CHECKPOINT).is_file():
        raise FileNotFoundError(f"{out / CHECKPOINT}: no checkpoint to resume from")
    return config_from_args(args, base=TrainConfig.load(out / "config.json"))


def _train_one(args, out: Path, cfg, resume: bool) -> int:
    from marl_nav.rl.train import train

    summary = train(cfg, out, resume=resume, progress=not args.no_progress)
    print(f"run directory: {out}")
    _report(out, summary)
    return 0


def _train_seeds(args, out: Path, cfgs, dirs: list[Path], resume: bool) -> int:
    from marl_nav.rl import paper_loop

    if cfgs[0].algorithm != "dqn":
        raise ValueError(
            f"--seeds trains DQN seeds in lockstep; --algorithm {cfgs[0].algorithm} trains one seed per run (--seed)"
        )
    if cfgs[0].loop != "lean":
        raise ValueError("--seeds trains in lockstep with the lean loop; --loop collector trains one seed per process")
    summaries = paper_loop.run(cfgs, dirs, resume=resume, progress=not args.no_progress, workers=args.workers)
    split = f", {min(args.workers, len(dirs))} processes" if args.workers > 1 else ""
    print(f"run directory: {out} ({len(dirs)} seeds{split})")
    for d, summary in zip(dirs, summaries, strict=True):
        print(f"{d.name}:")
        _report(d, summary)
    return 0


def _report(out: Path, summary: dict) -> None:
    print(
        f"episodes {summary['episodes']}, env steps {summary['env_steps']}, "
        f"wall {summary['wall_seconds']:.1f} s, success (last 100) {_percent(summary['success_last_100'])}"
    )
    selected = summary.get("selection") or {}
    if selected:
        print(
            f"selected snapshot: episode {selected['best_episode']} "
            f"(validation success {selected['best_val_success']:.0%} on {selected['validation_episodes']} "
            f"held-out training episodes) -> {out / 'best_model.pt'}"
        )
    for label, evaluation in (("final weights", summary["evaluation"]), ("selected", summary["evaluation_best"])):
        for name, r in evaluation.items():
            steps = f"mean steps {r['mean_steps']:.1f}" if r["successes"] else "no success"
            print(f"  greedy on {name} ({label}): {r['successes']}/{r['episodes']} successes, {steps}")


def resume_folder(args, checkpoint: str) -> Path:
    """The run folder --resume names, checked against --out and for its checkpoint file."""
    out = Path(args.resume)
    if args.out and Path(args.out) != out:
        raise ValueError(f"--out {args.out} and --resume {args.resume} name different run directories")
    if not (out / checkpoint).is_file():
        raise FileNotFoundError(f"{out / checkpoint}: no checkpoint to resume from")
    return out


def _percent(rate: float | None) -> str:
    return "n/a (no finished episode)" if rate is None else f"{rate:.0%}"
