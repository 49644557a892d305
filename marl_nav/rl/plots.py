"""The paper's training figures from a run's per-episode log (rows as in log.csv).

- Fig. 3 (`fig3_rewards.png`): (a) moving average of the episode reward, (b) its histogram.
- Fig. 4 (`fig4_success.png`): (a) successes in episodes 200-300, (b) in the last 100 episodes
  (2900-3000 for the paper's 3000), (c) the success rate over training (moving average),
  (d) counts of successful and failed episodes.

Shorter runs use the same panels on the episodes they have (the early window is clipped).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

WINDOW = 100  # episodes of the moving averages and of the last-episodes panel
EARLY = (200, 300)  # the paper's early window (Fig. 4a)


def moving_average(values: np.ndarray, window: int = WINDOW) -> np.ndarray:
    """Mean of the last `window` values at each episode (fewer at the start)."""
    values = np.asarray(values, dtype=float)
    if values.size == 0:
        return values
    csum = np.cumsum(np.insert(values, 0, 0.0))
    idx = np.arange(1, values.size + 1)
    lo = np.maximum(0, idx - window)
    return (csum[idx] - csum[lo]) / (idx - lo)


def _strip(ax, episodes: np.ndarray, success: np.ndarray, title: str) -> None:
    colors = np.where(success > 0, "tab:green", "tab:red")
    ax.bar(episodes, np.ones_like(episodes), width=1.0, color=colors)
    rate = success.mean() if success.size else float("nan")
    ax.set_title(f"{title}: {int(success.sum())}/{success.size} successes ({rate:.0%})")
    ax.set_yticks([])
    ax.set_xlabel("episode")


def training_figures(rows: Sequence[dict], out: str | Path) -> list[Path]:
    """Write fig3_rewards.png and fig4_success.png into `out`; returns their paths."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from marl_nav.plotting import save_figure

    out = Path(out)
    episode = np.array([r["episode"] for r in rows], dtype=int)
    reward = np.array([r["return"] for r in rows], dtype=float)
    success = np.array([r["success"] for r in rows], dtype=int)
    n = len(rows)

    fig, (a, b) = plt.subplots(1, 2, figsize=(11, 4))
    a.plot(episode, moving_average(reward), color="tab:blue")
    a.set(title=f"(a) moving average of episode reward ({WINDOW} episodes)", xlabel="episode", ylabel="reward")
    a.grid(alpha=0.3)
    b.hist(reward, bins=40, color="tab:blue", edgecolor="white")
    b.set(title="(b) histogram of episode rewards", xlabel="episode reward", ylabel="episodes")
    fig.tight_layout()
    paths = [save_figure(fig, out / "fig3_rewards.png")]
    plt.close(fig)

    fig, axes = plt.subplots(2, 2, figsize=(11, 7))
    lo, hi = min(EARLY[0], max(0, n - 2 * WINDOW)), min(EARLY[1], n)
    lo = min(lo, hi)
    _strip(axes[0, 0], episode[lo:hi], success[lo:hi], f"(a) episodes {lo}-{hi}")
    last = slice(max(0, n - WINDOW), n)
    _strip(axes[0, 1], episode[last], success[last], f"(b) episodes {max(0, n - WINDOW)}-{n}")
    axes[1, 0].plot(episode, moving_average(success), color="tab:green")
    axes[1, 0].set(
        title=f"(c) success rate ({WINDOW}-episode moving average)",
        xlabel="episode",
        ylabel="success rate",
        ylim=(0, 1.02),
    )
    axes[1, 0].grid(alpha=0.3)
    counts = [int(success.sum()), int(n - success.sum())]
    bars = axes[1, 1].bar(["success", "failure"], counts, color=["tab:green", "tab:red"])
    axes[1, 1].bar_label(bars)
    axes[1, 1].set(title=f"(d) successful and failed episodes (of {n})", ylabel="episodes")
    fig.tight_layout()
    paths.append(save_figure(fig, out / "fig4_success.png"))
    plt.close(fig)
    return paths


def compare_runs(runs: dict[str, str | Path], out: str | Path, x: str = "env_steps") -> Path:
    """One PNG of the 100-episode success-rate curves of several run directories (label -> dir),
    against env steps (`x="env_steps"`) or episodes (`x="episode"`)."""
    import csv

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from marl_nav.plotting import save_figure

    fig, ax = plt.subplots(figsize=(9, 5))
    for label, run in runs.items():
        with open(Path(run) / "log.csv", newline="") as f:
            rows = list(csv.DictReader(f))
        xs = np.array([float(r[x]) for r in rows])
        ax.plot(xs, moving_average([int(r["success"]) for r in rows]), label=label, lw=1.2)
    ax.set(xlabel=x.replace("_", " "), ylabel=f"success rate ({WINDOW}-episode moving average)", ylim=(0, 1))
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    path = save_figure(fig, out)
    plt.close(fig)
    return path


def obstacle_training_figure(rows: Sequence[dict], path: str | Path) -> Path:
    """An obstacle-training run's curve: the frozen robot's success and dynamic-collision rates
    and the obstacles' mean episode return, moving averages over episodes (rows as in its log.csv)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from marl_nav.plotting import save_figure

    steps = np.array([r["env_steps"] for r in rows], dtype=float)
    fig, (a, b) = plt.subplots(1, 2, figsize=(11, 4))
    for key, color in (("success", "tab:green"), ("dynamic_collision", "tab:red"), ("timeout", "tab:gray")):
        a.plot(steps, moving_average([r[key] for r in rows]), color=color, label=f"robot {key.replace('_', ' ')}")
    a.set(
        title=f"the frozen robot ({WINDOW}-episode moving average)", xlabel="env steps", ylabel="rate", ylim=(0, 1.02)
    )
    a.grid(alpha=0.3)
    a.legend(fontsize=8)
    b.plot(steps, moving_average([r["return"] for r in rows]), color="tab:blue")
    b.set(title="the obstacles' mean episode return", xlabel="env steps", ylabel="return")
    b.grid(alpha=0.3)
    fig.tight_layout()
    out = save_figure(fig, path)
    plt.close(fig)
    return out
