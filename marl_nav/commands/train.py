"""`marl-nav train`: DQN training of the robot with TorchRL (docs/training.md).

```
marl-nav train --preset paper --seed 0 --out runs/paper-s0     # the paper's protocol
marl-nav train --preset improved --seed 0 --out runs/improved-s0
marl-nav train --resume runs/paper-s0                          # continue a killed run
```

Every flag besides --out/--resume/--no-progress is a field of `marl_nav.rl.config.TrainConfig`;
a preset fills the fields not given.
"""

from __future__ import annotations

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
        "--checkpoint-every, --eval-*, --threads may change)",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    add_config_arguments(p)
    p.set_defaults(func=run)


def run(args) -> int:
    from marl_nav.rl.checkpoint import CHECKPOINT
    from marl_nav.rl.config import TrainConfig, config_from_args
    from marl_nav.rl.train import train

    if args.resume:
        out = resume_folder(args, CHECKPOINT)
        cfg = config_from_args(args, base=TrainConfig.load(out / "config.json"))
    else:
        cfg = config_from_args(args)
        out = Path(args.out or f"runs/{cfg.preset}-s{cfg.seed}")
    summary = train(cfg, out, resume=bool(args.resume), progress=not args.no_progress)
    print(f"run directory: {out}")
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
    return 0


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
