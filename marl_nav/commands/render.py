"""`marl-nav render`: the environment figure, trajectory figures and an animated GIF of an episode.

```
marl-nav render                                        # all three into results/render/
marl-nav render --only gif --scenario C --policy dwa --seed 1000003
marl-nav render --only trajectories --planners dqn,dwa --seed 1000000
```

- `environments.png`: maps A-D at t = 0 (like the paper's Fig. 5).
- `trajectories.png`: per map, every planner's path on the same seed, the obstacles' tracks faded
  (like Fig. 6). The obstacles' tracks do not depend on the robot, so every planner met the same ones.
- `episode_<scenario>_<policy>_<seed>.gif`: one episode, frame by frame.
The default seed is the first test seed (1_000_000), so the pictures show an episode of the tables.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from marl_nav.commands.compare import DEFAULT_PLANNERS, DEFAULT_SCENARIOS, split_names
from marl_nav.commands.simulate import add_obstacle_policy_argument
from marl_nav.commands.world import add_world_arguments, world_overrides

WHAT = ("environments", "trajectories", "gif")
END_MARKERS = {"success": "*", "timeout": "s"}  # anything else is a collision: "x"


def add_parser(subparsers) -> None:
    from marl_nav.evaluation import EVAL_SEED_BASE

    p = subparsers.add_parser(
        "render",
        help="figures: environments (Fig. 5), trajectories (Fig. 6) as PNG and an episode GIF",
        description="Draw the maps, every planner's trajectory on one seed, and an animated GIF of an episode.",
    )
    p.add_argument(
        "--only",
        default=",".join(WHAT),
        help=f"comma-separated subset of {','.join(WHAT)} (default all)",
    )
    p.add_argument("--scenarios", default=",".join(DEFAULT_SCENARIOS), help="maps of the PNG figures (default A,B,C,D)")
    p.add_argument(
        "--planners",
        default=",".join(DEFAULT_PLANNERS),
        help=f"planners drawn in trajectories.png (default {','.join(DEFAULT_PLANNERS)})",
    )
    p.add_argument("--scenario", default="C", help="map of the GIF (default C)")
    p.add_argument("--policy", default="dqn", help="planner of the GIF (default dqn)")
    p.add_argument("--seed", type=int, default=EVAL_SEED_BASE, help=f"episode seed (default {EVAL_SEED_BASE})")
    p.add_argument("--speed", type=int, default=1, help="obstacle speed k (default 1)")
    p.add_argument("--fps", type=float, default=4, help="GIF frames per second (default 4)")
    p.add_argument(
        "--planner-arg",
        action="append",
        default=[],
        metavar="PLANNER:KEY=VALUE",
        help="keyword argument for one planner's factory (repeatable)",
    )
    p.add_argument("--checkpoint", default=None, metavar="PATH", help="dqn checkpoint (default: the shipped one)")
    add_obstacle_policy_argument(p)
    p.add_argument("--out", default="results/render", help="output folder (default results/render)")
    add_world_arguments(p)
    p.set_defaults(func=run)


def play(scenario, planner, seed: int, frames: bool = False):
    """One episode with the PettingZoo env (`marl_nav.run_episode`), optionally with RGB frames;
    the scenario gets the planner's own settings (a learned planner's observation and actions)."""
    from marl_nav import parallel_env, run_episode
    from marl_nav.policies.planner import scenario_for

    env = parallel_env(scenario_for(scenario, planner), render_mode="rgb_array" if frames else None)
    return run_episode(env, planner, seed=seed, record_frames=frames)


def environments_figure(scenarios: Sequence, path: str | Path) -> Path:
    """The maps at t = 0, one panel each (Fig. 5)."""
    from marl_nav.plotting import scenario_figure

    return scenario_figure(list(scenarios), path, cols=min(4, len(scenarios)))


def trajectories_figure(scenarios: Sequence, planners: dict, seed: int, path: str | Path) -> Path:
    """Per map, each planner's path from the same seed over the obstacles' faded tracks (Fig. 6).

    `planners` maps a label to a planner. Paths are offset slightly per planner so overlapping ones
    stay visible; the end of each is marked: star success, x collision, square timeout. Walkers
    that react to the robot (`chase`, learned policies) walk differently for each planner: their
    tracks are then drawn per planner, faded in the planner's colour.
    """
    import numpy as np
    from matplotlib.figure import Figure

    from marl_nav.plotting import draw_state, save_figure, scenario_title
    from marl_nav.policies import obstacle_policy
    from marl_nav.render import COLORS

    cols = min(4, len(scenarios))
    rows = -(-len(scenarios) // cols)
    fig = Figure(figsize=(3.4 * cols, 3.7 * rows + 0.6), layout="constrained")
    axes = fig.subplots(rows, cols, squeeze=False).ravel()
    colors = [f"C{i}" for i in range(10)]
    handles = {}
    for ax, scenario in zip(axes, scenarios, strict=False):
        episodes = {name: play(scenario, planner, seed) for name, planner in planners.items()}
        state = scenario.initial_state([seed])
        ends = [f"{n} {e.outcome.split('_')[0]} {e.steps}" for n, e in episodes.items()]
        lines = [", ".join(ends[i : i + 2]) for i in range(0, len(ends), 2)]  # two planners a line
        draw_state(ax, scenario, state, title="\n".join([f"{scenario_title(scenario)}, seed {seed}", *lines]))
        n = len(episodes)
        if obstacle_policy(scenario.obstacle_policy).robot_dependent:  # each planner met its own walkers
            walks = [(np.array(e.obstacle_paths), colors[j % 10]) for j, e in enumerate(episodes.values())]
        else:  # the same for every planner (the longest episode shows the most of them)
            longest = max(episodes.values(), key=lambda e: len(e.obstacle_paths))
            walks = [(np.array(longest.obstacle_paths), np.array(COLORS["obstacle"]) / 255)]
        for tracks, color in walks:  # tracks: (T + 1, K, 2)
            for i in range(tracks.shape[1]):
                ax.plot(tracks[:, i, 0], tracks[:, i, 1], color=color, alpha=0.25, linewidth=1.0)
        for j, (name, ep) in enumerate(episodes.items()):
            offset = 0.25 * (j - (n - 1) / 2) / max(1, n - 1) if n > 1 else 0.0
            xy = np.array(ep.robot_path, dtype=float) + offset
            (line,) = ax.plot(xy[:, 0], xy[:, 1], color=colors[j % 10], linewidth=1.4, alpha=0.9)
            marker = END_MARKERS.get(ep.outcome, "x")
            ax.plot(xy[-1, 0], xy[-1, 1], marker=marker, color=colors[j % 10], markersize=8, zorder=5)
            handles[name] = line
    for ax in axes[len(scenarios) :]:
        ax.set_visible(False)
    fig.legend(
        list(handles.values()),
        list(handles),
        loc="outside lower center",
        ncols=len(handles),
        fontsize=8,
        frameon=False,
        title="robot paths (end: * success, x collision, square timeout); faded red: obstacle tracks",
        title_fontsize=7,
    )
    return save_figure(fig, path, dpi=130)


def episode_gif(scenario, planner, label: str, seed: int, path: str | Path, fps: float = 4):
    """An animated GIF of one episode, the step and outcome printed above each frame."""
    from marl_nav.plotting import write_gif

    ep = play(scenario, planner, seed, frames=True)
    captions = [f"{scenario.name}  {label}  seed {seed}  t={t}" for t in range(len(ep.frames))]
    captions[-1] += f"  {ep.outcome}"
    return write_gif(ep.frames, path, fps=fps, captions=captions, hold=[len(ep.frames) - 1]), ep


def run(args) -> int:
    from marl_nav.commands.compare import planner_kwargs_from_args
    from marl_nav.evaluation import build_planner, check_planners
    from marl_nav.scenario import load_scenario

    what = split_names(args.only, "--only")
    for w in what:
        if w not in WHAT:
            raise ValueError(f"--only: unknown figure {w!r}; allowed: {', '.join(WHAT)}")
    planners = split_names(args.planners, "--planners") if "trajectories" in what else []
    used = list(dict.fromkeys([*planners, *([args.policy] if "gif" in what else [])]))
    check_planners(used)
    kwargs = planner_kwargs_from_args(args, used)
    overrides = {"speed": args.speed, **world_overrides(args)}
    if args.obstacle_policy:
        overrides["obstacle_policy"] = args.obstacle_policy
    names = split_names(args.scenarios, "--scenarios")
    out = Path(args.out)
    written = []
    if "environments" in what:
        written.append(environments_figure([load_scenario(s) for s in names], out / "environments.png"))
    scenarios = [load_scenario(s, **overrides) for s in names] if "trajectories" in what else []
    if "trajectories" in what:
        built = {name: build_planner(name, kwargs.get(name)) for name in planners}
        written.append(trajectories_figure(scenarios, built, args.seed, out / "trajectories.png"))
    if "gif" in what:
        scenario = load_scenario(args.scenario, **overrides)
        name = f"episode_{scenario.name}_{args.policy}_{args.seed}.gif"
        path, ep = episode_gif(
            scenario, build_planner(args.policy, kwargs.get(args.policy)), args.policy, args.seed, out / name, args.fps
        )
        written.append(path)
        print(f"episode: {scenario.name} {args.policy} seed {args.seed}: {ep.outcome} after {ep.steps} steps")
    for path in written:
        print(f"wrote {path}")
    return 0
