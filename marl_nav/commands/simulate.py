"""`marl-nav simulate`: play episodes of a scenario with a robot planner and print what happened.

```
marl-nav simulate --scenario A --policy random --episodes 10 --seed 0 --render out.gif
```

Episode i is played from seed SEED + i, so a run is reproducible and any single episode can be
replayed with `--seed SEED+i --episodes 1`.
"""

from __future__ import annotations

import ast
import sys
from collections import Counter

from tqdm import tqdm

from marl_nav.commands.world import add_world_arguments, world_overrides
from marl_nav.policies.registry import make_planner, planner_names

OUTCOMES = ("success", "collision", "timeout")


def add_parser(subparsers) -> None:
    p = subparsers.add_parser(
        "simulate",
        help="play episodes with a robot planner; print outcomes, optionally write a GIF",
        description="Play episodes of a scenario with a robot planner and the scenario's obstacle policy. "
        "Episode i uses seed SEED + i.",
    )
    p.add_argument("--scenario", default="A", help="a shipped name (A, B, C, D, train) or a .toml path (default A)")
    p.add_argument(
        "--policy",
        default="random",
        help=f"robot planner, a name from marl_nav.policies.registry.PLANNERS: {', '.join(planner_names())} (default random)",
    )
    p.add_argument(
        "--policy-arg",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="keyword argument for the planner's factory (repeatable; VALUE is read as a Python literal if it is one)",
    )
    p.add_argument("--episodes", type=int, default=10, help="number of episodes (default 10)")
    p.add_argument("--seed", type=int, default=0, help="seed of the first episode (default 0)")
    p.add_argument("--speed", type=int, default=None, help="override the obstacles' speed k (sub-moves per step)")
    p.add_argument("--max-steps", type=int, default=None, help="override the episode step limit")
    add_obstacle_policy_argument(p)
    p.add_argument(
        "--render",
        default=None,
        metavar="OUT.gif",
        help="write an animated GIF of the first --render-episodes episodes",
    )
    p.add_argument(
        "--render-episodes",
        type=int,
        default=None,
        metavar="N",
        help="episodes in the GIF (default: all played, at most 10)",
    )
    p.add_argument("--fps", type=float, default=4, help="GIF frames per second (default 4)")
    add_world_arguments(p)
    p.set_defaults(func=run)


def add_obstacle_policy_argument(p) -> None:
    """--obstacle-policy SPEC, shared by every command that plays episodes."""
    p.add_argument(
        "--obstacle-policy",
        default=None,
        metavar="SPEC",
        help=OBSTACLE_POLICY_HELP,
    )


OBSTACLE_POLICY_HELP = (
    "the walkers' behaviour instead of the scenario's: random_walk, stationary, chase, the .pt of a learned"
    " policy (marl-nav train-obstacles) or mix:A,B,... (one member per episode)"
)


def parse_policy_args(items: list[str]) -> dict:
    """`["eps=0.1", "path=ckpt.pt"]` -> `{"eps": 0.1, "path": "ckpt.pt"}`."""
    kwargs = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key.isidentifier():
            raise ValueError(f"--policy-arg {item!r}: must be KEY=VALUE with KEY a Python identifier")
        try:
            kwargs[key] = ast.literal_eval(value)
        except (ValueError, SyntaxError):
            kwargs[key] = value  # a plain string such as a path
    return kwargs


def outcome_class(outcome: str) -> str:
    """success / collision / timeout (the three collision kinds count as collision)."""
    return "collision" if outcome.startswith("collision") else outcome


def run(args) -> int:
    from marl_nav import parallel_env, run_episode

    if args.episodes < 1:
        raise ValueError(f"--episodes: must be >= 1, got {args.episodes}")
    n_render = 0
    if args.render and args.fps <= 0:
        raise ValueError(f"--fps: must be > 0, got {args.fps}")
    if args.render:
        n_render = args.render_episodes if args.render_episodes is not None else min(args.episodes, 10)
        if not 1 <= n_render <= args.episodes:
            raise ValueError(f"--render-episodes: must be in 1..{args.episodes} (--episodes), got {n_render}")
    overrides = {
        k: v
        for k, v in (("speed", args.speed), ("max_steps", args.max_steps), ("obstacle_policy", args.obstacle_policy))
        if v is not None
    } | world_overrides(args)
    planner = make_planner(args.policy, **parse_policy_args(args.policy_arg))
    # a learned planner's own observation layout and action set (`scenario_overrides`) apply last
    overrides |= dict(getattr(planner, "scenario_overrides", None) or {})
    env = parallel_env(args.scenario, render_mode="rgb_array" if n_render else None, **overrides)
    s = env.scenario
    print(
        f"scenario {s.name} ({s.width}x{s.height}, {s.n_obstacles} dynamic obstacles, {s.obstacle_policy}, "
        f"speed {s.speed}, max_steps {s.max_steps}, {s.actions} robot actions, collision {s.collision}), policy {args.policy}, "
        f"episodes {args.episodes}, seeds {args.seed}..{args.seed + args.episodes - 1}"
    )

    counts: Counter[str] = Counter()
    steps, returns = [], []
    frames, captions, hold = [], [], []
    episodes = range(args.episodes)
    bar = tqdm(episodes, desc="episodes", unit="ep", leave=False, disable=None, file=sys.stderr)
    for i in bar:
        seed = args.seed + i
        record = i < n_render
        ep = run_episode(env, planner, seed=seed, record_frames=record)
        counts[outcome_class(ep.outcome)] += 1
        steps.append(ep.steps)
        returns.append(ep.episode_return)
        bar.write(
            f"episode {i:3d}  seed {seed:6d}  {ep.outcome:<18s} steps {ep.steps:4d}  return {ep.episode_return:+.1f}"
        )
        if record:
            for t, frame in enumerate(ep.frames):
                last = t == len(ep.frames) - 1
                captions.append(f"scenario {s.name}  seed {seed}  t={t}" + (f"  {ep.outcome}" if last else ""))
                frames.append(frame)
            hold.append(len(frames) - 1)
    bar.close()
    env.close()

    n = args.episodes
    print(
        f"summary: {n} episodes, success {counts['success']}, collision {counts['collision']}, "
        f"timeout {counts['timeout']}, success rate {counts['success'] / n:.2f}, "
        f"mean steps {sum(steps) / n:.1f}, mean return {sum(returns) / n:+.2f}"
    )
    if n_render:
        from marl_nav.plotting import write_gif

        write_gif(frames, args.render, fps=args.fps, captions=captions, hold=hold)
        print(f"wrote {args.render} ({len(frames)} frames, episodes 0..{n_render - 1} of {n})")
    return 0
