"""Figures (matplotlib) and animations (pillow) of scenarios, states and episodes.

The pictures use the colours of `marl_nav.render` so a PNG, a GIF frame and an `rgb_array`
render look alike. Files are written atomically (a temporary file in the same directory, then
`os.replace`), so an interrupted run never leaves half a picture behind.

```python
from marl_nav import load_scenario
from marl_nav.plotting import scenario_figure, write_gif

scenario_figure([load_scenario(n) for n in "ABCD"], "maps.png")
write_gif(episode.frames, "episode.gif", fps=4)  # frames: (H, W, 3) uint8, e.g. from run_episode
```
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from marl_nav.core import State
from marl_nav.files import atomic_write
from marl_nav.render import COLORS
from marl_nav.scenario import Scenario


def _rgb(name: str) -> tuple[float, float, float]:
    return tuple(c / 255 for c in COLORS[name])


def draw_state(
    ax,
    scenario: Scenario,
    state: State,
    i: int = 0,
    path: Sequence[tuple[int, int]] | None = None,
    title: str | None = None,
    show_start: bool = True,
) -> None:
    """Draw environment `i` of `state` on a matplotlib axes, y up, one unit per cell.

    Static obstacles are dark cells, the goal a green cell, the start a light-blue cell, dynamic
    obstacles red discs and the robot a blue disc. `path` (robot cells in order) is drawn as a
    line, e.g. an `Episode.robot_path`.
    """
    walls = state.walls[i]
    w, h = walls.shape
    img = np.empty((w, h, 3))
    img[:] = _rgb("free")
    img[walls] = _rgb("wall")
    drawn_start = scenario.generator is not None and scenario.generator.random_start_goal
    if show_start and not (drawn_start and state.t[i] > 0):  # a drawn start is the robot's cell at t = 0
        img[tuple(state.robot[i] if drawn_start else scenario.start)] = _rgb("start")
    img[tuple(state.goal[i])] = _rgb("goal")
    ax.imshow(img.transpose(1, 0, 2), origin="lower", extent=(-0.5, w - 0.5, -0.5, h - 0.5), interpolation="nearest")
    # cell borders
    ax.set_xticks(np.arange(-0.5, w, 1), minor=True)
    ax.set_yticks(np.arange(-0.5, h, 1), minor=True)
    ax.grid(which="minor", color=_rgb("line"), linewidth=0.5)
    ax.tick_params(which="minor", length=0)
    step = 1 if max(w, h) <= 16 else 5
    ax.set_xticks(range(0, w, step))
    ax.set_yticks(range(0, h, step))
    ax.tick_params(labelsize=6, length=2)
    if path is not None and len(path) > 1:
        xs, ys = np.asarray(path).T
        ax.plot(xs, ys, color=_rgb("robot"), linewidth=1.2, alpha=0.7)
    obstacles = np.asarray(state.obstacles[i]).reshape(-1, 2)
    obstacles = obstacles[obstacles[:, 0] >= 0]  # absent walkers (core.ABSENT) are not drawn
    if len(obstacles):
        ax.scatter(obstacles[:, 0], obstacles[:, 1], s=36 * (15 / max(w, h)) ** 2, color=_rgb("obstacle"), zorder=3)
    rx, ry = state.robot[i]
    ax.scatter([rx], [ry], s=48 * (15 / max(w, h)) ** 2, color=_rgb("robot"), edgecolors="white", zorder=4)
    ax.set_xlim(-0.5, w - 0.5)
    ax.set_ylim(-0.5, h - 0.5)
    ax.set_aspect("equal")
    if title:
        ax.set_title(title, fontsize=8)


def legend_handles():
    """Legend entries for the symbols `draw_state` uses."""
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    return [
        Patch(color=_rgb("wall"), label="static obstacle"),
        Patch(color=_rgb("start"), label="start"),
        Patch(color=_rgb("goal"), label="goal"),
        Line2D([], [], marker="o", linestyle="", color=_rgb("robot"), label="robot"),
        Line2D([], [], marker="o", linestyle="", color=_rgb("obstacle"), label="dynamic obstacle"),
    ]


def scenario_title(scenario: Scenario, state: State | None = None, i: int = 0) -> str:
    """`A: 8 static, 3 dynamic, k=1` (static cells counted on `state` when given)."""
    if state is None:
        return (
            f"{scenario.name}: {int(scenario.walls.sum())} static, {scenario.n_obstacles} dynamic, k={scenario.speed}"
        )
    walkers = int((state.obstacles[i, :, 0] >= 0).sum())  # absent walkers (core.ABSENT) aside
    k = int(state.speed[i]) or scenario.speed
    return f"{scenario.name}: {int(state.walls[i].sum())} static, {walkers} dynamic, k={k}"


def scenario_figure(
    scenarios: Sequence[Scenario],
    path: str | Path,
    seeds: int | Sequence[int] = 0,
    titles: Sequence[str] | None = None,
    cols: int | None = None,
    dpi: int = 120,
) -> Path:
    """Save a PNG with one panel per scenario at its t = 0 state, in a row (or `cols` per row).

    `seeds` (one, or one per panel) chooses the layout of a generated scenario such as `train`,
    so `scenario_figure([train] * 4, path, seeds=[0, 1, 2, 3])` shows four sample layouts.
    """
    from matplotlib.figure import Figure

    n = len(scenarios)
    if n == 0:
        raise ValueError("scenario_figure: no scenarios to draw")
    seeds = [seeds] * n if isinstance(seeds, int) else list(seeds)
    if len(seeds) != n:
        raise ValueError(f"scenario_figure: {len(seeds)} seeds for {n} scenarios; give one seed or one per scenario")
    cols = cols or n
    rows = math.ceil(n / cols)
    legend_cols = 5 if cols >= 2 else 3  # one legend row under two or more panels, two under one
    fig = Figure(figsize=(max(2.6 * cols, 3.4), 2.6 * rows + (0.4 if cols >= 2 else 0.6)), layout="constrained")
    axes = fig.subplots(rows, cols, squeeze=False).ravel()
    for k, (scenario, seed) in enumerate(zip(scenarios, seeds, strict=True)):
        state = scenario.initial_state([seed])
        title = titles[k] if titles else scenario_title(scenario, state)
        draw_state(axes[k], scenario, state, title=title)
    for ax in axes[n:]:
        ax.set_visible(False)
    fig.legend(handles=legend_handles(), loc="outside lower center", ncols=legend_cols, fontsize=7, frameon=False)
    return save_figure(fig, path, dpi=dpi)


def save_figure(fig, path: str | Path, dpi: int = 120) -> Path:
    """Save a matplotlib figure atomically; the format follows the file's suffix (default PNG)."""
    fmt = Path(path).suffix.lstrip(".").lower() or "png"
    return atomic_write(path, lambda tmp: fig.savefig(tmp, format=fmt, dpi=dpi))


def caption_frame(frame: np.ndarray, text: str, height: int = 18) -> np.ndarray:
    """`frame` (H, W, 3) uint8 with a white strip of `text` on top."""
    from PIL import Image, ImageDraw, ImageFont

    img = Image.new("RGB", (frame.shape[1], frame.shape[0] + height), "white")
    img.paste(Image.fromarray(np.ascontiguousarray(frame, dtype=np.uint8)), (0, height))
    font = ImageFont.load_default(size=height - 6)
    ImageDraw.Draw(img).text((4, 2), text, fill=(0, 0, 0), font=font)
    return np.asarray(img)


def write_gif(
    frames: Sequence[np.ndarray],
    path: str | Path,
    fps: float = 4,
    captions: Sequence[str] | None = None,
    hold: Sequence[int] | None = None,
) -> Path:
    """Write (H, W, 3) uint8 frames as a looping animated GIF at `fps` frames per second.

    `captions` (one per frame) are printed above the frames; `hold` lists frame indices shown
    for 4x as long (e.g. the last frame of each episode, so its outcome can be seen).
    """
    from PIL import Image

    if len(frames) == 0:
        raise ValueError(f"{path}: no frames to write")
    if captions is not None:
        if len(captions) != len(frames):
            raise ValueError(f"{path}: {len(captions)} captions for {len(frames)} frames")
        frames = [caption_frame(f, c) for f, c in zip(frames, captions, strict=True)]
    if fps <= 0:
        raise ValueError(f"{path}: fps must be > 0, got {fps}")
    images = [Image.fromarray(np.ascontiguousarray(f, dtype=np.uint8)) for f in frames]
    ms = max(20, round(1000 / fps))  # GIF delays are in 10 ms units; browsers slow down delays < 20 ms
    held = set(hold or ())
    durations = [ms * 4 if k in held else ms for k in range(len(images))]

    def write(tmp: Path) -> None:
        images[0].save(
            tmp,
            format="GIF",
            save_all=True,
            append_images=images[1:],
            duration=durations,
            loop=0,
            optimize=False,
            disposal=1,
        )

    return atomic_write(path, write)
