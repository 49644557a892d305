"""`marl-nav train-obstacles`: the K obstacles learn as one TorchRL group against a frozen robot.

```
marl-nav train-obstacles --scenario B --objective adversary --robot dqn --out runs/adv-dqn
marl-nav train-obstacles --objective yield --robot astar --out runs/yield-astar
marl-nav train-obstacles --robot dqn --checkpoint runs/paper-s0 --out runs/adv-mine
marl-nav train-obstacles --rounds 2 --out runs/rounds          # obstacles, robot, obstacles, robot
marl-nav train-obstacles --resume runs/adv-dqn                 # continue a killed run
marl-nav train-obstacles --logger tensorboard --out runs/adv   # TorchRL logger beside batches.csv (csv by default)
```

Every flag besides --out/--resume/--checkpoint/--no-progress is a field of
`marl_nav.rl.obstacle_config.ObstacleConfig` (docs/obstacles.md). The run folder's obstacles.pt
is the learned policy: `--obstacle-policy runs/adv-dqn/obstacles.pt` on simulate, compare,
stress, render and reproduce, or `policy = "..."` in a scenario's [obstacles] table.
"""

from __future__ import annotations

from pathlib import Path


def add_parser(subparsers) -> None:
    from marl_nav.rl.config import LOGGERS, add_config_arguments
    from marl_nav.rl.obstacle_config import CRITICS, ObstacleConfig

    p = subparsers.add_parser(
        "train-obstacles",
        help="train the obstacles (MAPPO) as adversaries or yielding pedestrians against a frozen robot",
        description="The K obstacles of a scenario learn as one TorchRL group (MAPPO: ClipPPOLoss, a shared "
        "MultiAgentMLP actor, a centralized critic) against a frozen robot planner, under the same rules. "
        "Writes config.json, log.csv, batches.csv, checkpoint.pt, obstacles.pt (the learned policy), "
        "training.png, summary.json and the TorchRL logger's logs/ into --out; with --rounds N, one folder per round.",
    )
    p.add_argument("--out", default=None, help="run directory (default runs/obstacles-<objective>-<robot>-s<seed>)")
    p.add_argument(
        "--checkpoint",
        default=None,
        metavar="DIR",
        help="checkpoint of the robot planner (a run folder or model file; same as --robot-checkpoint)",
    )
    p.add_argument(
        "--resume",
        default=None,
        metavar="DIR",
        help="continue the run in DIR from its last checkpoint (its config.json; only --frames, "
        "--checkpoint-every, --eval-episodes, --threads, --logger may change)",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    add_config_arguments(p, ObstacleConfig, choices={"critic": CRITICS, "logger": LOGGERS}, label="default")
    p.set_defaults(func=run)


def run(args) -> int:
    from dataclasses import replace

    from marl_nav.commands.train import resume_folder
    from marl_nav.rl.config import given_fields
    from marl_nav.rl.obstacle_config import ObstacleConfig
    from marl_nav.rl.train_obstacles import CHECKPOINT, alternate, train_obstacles

    given = given_fields(args, ObstacleConfig)
    if args.checkpoint is not None:
        if given.get("robot_checkpoint", args.checkpoint) != args.checkpoint:
            raise ValueError("--checkpoint and --robot-checkpoint name different robot checkpoints; give one")
        if not Path(args.checkpoint).exists():
            raise FileNotFoundError(f"--checkpoint {args.checkpoint}: no such file or folder")
        given["robot_checkpoint"] = args.checkpoint
    if args.resume:
        out = resume_folder(args, CHECKPOINT)
        cfg = replace(ObstacleConfig.load(out / "config.json"), **given)
    else:
        cfg = ObstacleConfig(**given)
        out = Path(args.out or f"runs/obstacles-{cfg.objective}-{cfg.robot}-s{cfg.seed}")
    from marl_nav.policies.registry import make_planner

    make_planner(cfg.robot, **cfg.robot_args)  # a wrong planner or checkpoint fails here, in one line
    if cfg.rounds > 1:
        if args.resume:
            raise ValueError("--resume continues one obstacle run; resume a round's folder (DIR/round-N/obstacles)")
        rounds = alternate(cfg, out, progress=not args.no_progress)
        for r in rounds:
            print(f"round {r['round']}: {_against(r['obstacles']['evaluation'])}; robot -> {r['robot']}")
        print(f"run directory: {out}")
        return 0
    summary = train_obstacles(cfg, out, resume=bool(args.resume), progress=not args.no_progress)
    print(f"run directory: {out} (learned policy: {out / 'obstacles.pt'})")
    print(
        f"env steps {summary['env_steps']}, episodes {summary['episodes']}, wall {summary['wall_seconds']:.1f} s, "
        f"robot success (last 200 training episodes) {_percent(summary['robot_success_last_200'])}"
    )
    if summary["evaluation"]:
        print(f"robot {cfg.robot} on {cfg.eval_episodes} test seeds: {_against(summary['evaluation'])}")
    return 0


def _against(evaluation: dict) -> str:
    return ", ".join(f"{_percent(r['success'])} success against {name} walkers" for name, r in evaluation.items())


def _percent(rate: float | None) -> str:
    return "n/a" if rate is None else f"{rate:.1%}"
