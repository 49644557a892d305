"""A sweep's summary: per-cell results, cross-seed aggregates (rliable), figures.

Cells that differ only in their seed form a *group* (a configuration). For each group, the score
matrix has one row per seed (run) and one column per evaluation task (test scenario x speed);
a score is the trained planner's greedy success rate on that task. From it, through `rliable`
(Agarwal et al. 2021, "Deep RL at the edge of the statistical precipice"):

- the interquartile mean (IQM) and the mean, each with a stratified-bootstrap 95 % interval
  (`rliable.library.get_interval_estimates`, runs resampled within each task);
- the performance profile: the fraction of (run, task) scores above each threshold tau, with
  its 95 % band (`rliable.library.create_performance_profile`);
- the IQM of the training success over the last 100 episodes (one task).

rliable's bootstrap draws from numpy's global generator whatever `random_state` it is given, so
every call runs under a fixed global seed (`BOOTSTRAP_SEED`), restored afterwards: the same
results give the same intervals on every run.
"""

from __future__ import annotations

import json
import math
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from marl_nav.files import atomic_write_text
from marl_nav.stats import BOOTSTRAP_RESAMPLES, BOOTSTRAP_SEED
from marl_nav.sweep.spec import Sweep, TrainingCell
from marl_nav.sweep.tasks import CELL_RECORD, REFERENCE_RECORD, cell_folder, read_record, reference_folder

TAUS = np.linspace(0.0, 1.0, 101)  # thresholds of the performance profiles (success rates)
METRICS = ("IQM", "mean")


@contextmanager
def seeded_numpy(seed: int = BOOTSTRAP_SEED):
    """numpy's global generator seeded inside the block and restored after."""
    state = np.random.get_state()
    np.random.seed(seed)
    try:
        yield
    finally:
        np.random.set_state(state)


def _iqm_and_mean(scores: np.ndarray) -> np.ndarray:
    from rliable import metrics

    return np.array([metrics.aggregate_iqm(scores), metrics.aggregate_mean(scores)])


def interval_estimates(score_dict: dict[str, np.ndarray], reps: int | None = None) -> dict[str, dict]:
    """IQM and mean of each (runs x tasks) score matrix with stratified-bootstrap 95 % intervals
    (`reps` resamples; default `BOOTSTRAP_RESAMPLES`)."""
    from rliable import library

    with seeded_numpy():
        points, intervals = library.get_interval_estimates(score_dict, _iqm_and_mean, reps=reps or BOOTSTRAP_RESAMPLES)
    return {
        key: {
            metric: {
                "value": float(points[key][i]),
                "lo": float(intervals[key][0, i]),
                "hi": float(intervals[key][1, i]),
            }
            for i, metric in enumerate(METRICS)
        }
        | {"runs": int(score_dict[key].shape[0]), "tasks": int(score_dict[key].shape[1])}
        for key in score_dict
    }


def performance_profiles(score_dict: dict[str, np.ndarray], reps: int | None = None):
    """Fraction of (run, task) scores above each tau of TAUS, with 95 % bands (rliable; `reps`
    resamples, default `BOOTSTRAP_RESAMPLES`)."""
    from rliable import library

    with seeded_numpy():
        return library.create_performance_profile(score_dict, TAUS, reps=reps or BOOTSTRAP_RESAMPLES)


# ---------------------------------------------------------------------------------------------
# collecting the records


def group_label(sweep: Sweep, cell: TrainingCell) -> str:
    """A group's name: its values on the varying axes other than the seed (or the sweep's name)."""
    parts = [f"{k}={_short(cell.axes[k])}" for k in sweep.varying if k != "seed"]
    return ", ".join(parts) or sweep.name


def _short(value) -> str:
    return value if isinstance(value, str) else json.dumps(value, separators=(",", ":"))


def _scenario_name(name: str) -> str:
    return Path(name).stem if name.endswith(".toml") else name


def _task(row: dict) -> str:
    return f"{row['scenario']}@{row['speed']}x"


def collect(out: str | Path, sweep: Sweep) -> tuple[dict[str, dict], dict[str, dict]]:
    """The records of the finished cells and references, by name."""
    cells = {c.name: r for c in sweep.cells if (r := read_record(cell_folder(out, c) / CELL_RECORD)) is not None}
    references = {
        ref.name: r for ref in sweep.references if (r := read_record(reference_folder(out, ref) / REFERENCE_RECORD))
    }
    return cells, references


def score_matrices(sweep: Sweep, records: dict[str, dict]) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray], dict]:
    """Per group: the greedy success matrix (seeds x tasks), the training success column (seeds x 1)
    and the names of the tasks (`scenario@speed`; groups trained at other speeds play other tasks)."""
    greedy, training, tasks = {}, {}, {}
    groups: dict[str, list[dict]] = {}
    for cell in sweep.cells:
        if cell.name in records:
            groups.setdefault(group_label(sweep, cell), []).append(records[cell.name])
    for label, rows in groups.items():
        evaluated = [r for r in rows if r["evaluation"]]
        if evaluated:
            tasks[label] = [_task(e) for e in evaluated[0]["evaluation"]]
            greedy[label] = np.array([[e["success"] for e in r["evaluation"]] for r in evaluated], dtype=float)
        last = [r["train"]["success_last_100"] for r in rows if r["train"]["success_last_100"] is not None]
        if last:
            training[label] = np.array(last, dtype=float).reshape(-1, 1)
    return greedy, training, tasks


# ---------------------------------------------------------------------------------------------
# summary.md, aggregates.json and the figures


def write_summary(out: str | Path, sweep: Sweep, failed: dict[str, str] | None = None, command: str = "") -> list[Path]:
    """DIR/summary.md, DIR/aggregates.json and DIR/figures/*.png from the finished cells."""
    out = Path(out)
    failed = failed or {}
    records, references = collect(out, sweep)
    greedy, training, tasks = score_matrices(sweep, records)
    aggregates = {
        "greedy_success": interval_estimates(greedy) if greedy else {},
        "training_success_last_100": interval_estimates(training) if training else {},
        "tasks": tasks,
        "resamples": BOOTSTRAP_RESAMPLES,
        "bootstrap_seed": BOOTSTRAP_SEED,
    }
    written = [atomic_write_text(out / "aggregates.json", json.dumps(aggregates, indent=1) + "\n")]
    figures = _figures(out, sweep, records, greedy, aggregates)
    written += figures
    lines = _markdown(sweep, records, references, aggregates, failed, figures, out, command)
    written.insert(0, atomic_write_text(out / "summary.md", "\n".join(lines) + "\n"))
    return written


def _pct(x: float | None) -> str:
    return "-" if x is None or (isinstance(x, float) and math.isnan(x)) else f"{100 * x:.1f}"


def _ci(a: dict) -> str:
    return f"{_pct(a['value'])} [{_pct(a['lo'])}, {_pct(a['hi'])}]"


def _markdown(sweep, records, references, aggregates, failed, figures, out: Path, command: str) -> list[str]:
    total = len(sweep.cells) + len(sweep.references)
    lines = [f"# Sweep `{sweep.name}`", ""]
    if sweep.description:
        lines += [sweep.description, ""]
    lines += [
        f"- sweep file: `{sweep.source}`" + (f"; command: `{command}`" if command else ""),
        "- axes: " + "; ".join(f"`{k}` = {', '.join(_short(v) for v in vs)}" for k, vs in sweep.axes.items()),
        f"- cells finished: {len(records)} of {len(sweep.cells)} trainings, {len(references)} of "
        f"{len(sweep.references)} references ({total} tasks)",
    ]
    if sweep.evaluation:
        e = sweep.evaluation
        lines.append(
            f"- evaluation: {', '.join(e.planners)} on {', '.join(_scenario_name(n) for n in e.scenarios)}, "
            f"{e.episodes} episodes per task "
            f"(test seeds 1000000..{1_000_000 + e.episodes - 1}), speeds "
            + (", ".join(map(str, e.speeds)) if e.speeds else "the cell's own")
            + f", weights of the trained run: {e.weights}"
        )
    if failed:
        lines += ["", f"**{len(failed)} failed** (run the sweep again to retry them):", ""]
        lines += [f"- {name}: {message}" for name, message in failed.items()]

    greedy, training = aggregates["greedy_success"], aggregates["training_success_last_100"]
    if greedy or training:
        lines += [
            "",
            "## Across seeds",
            "",
            "Success in %, point estimate [stratified-bootstrap 95 % interval] over the seeds of each group "
            f"(rliable, {aggregates['resamples']} resamples). Greedy success pools the trained planner's "
            "evaluation tasks (scenario@speed); training success is that of the last 100 training episodes.",
            "",
            "| group | seeds | tasks | greedy IQM | greedy mean | training IQM | training mean |",
            "|---|---:|---|---|---|---|---|",
        ]
        for label in dict.fromkeys([*greedy, *training]):
            g, t = greedy.get(label), training.get(label)
            runs = (g or t)["runs"]
            lines.append(
                f"| {label} | {runs} | {', '.join(aggregates['tasks'].get(label, [])) or '-'} | "
                f"{_ci(g['IQM']) if g else '-'} | {_ci(g['mean']) if g else '-'} | "
                f"{_ci(t['IQM']) if t else '-'} | {_ci(t['mean']) if t else '-'} |"
            )
    if figures:
        lines += [""] + [f"![{p.stem}]({p.relative_to(out).as_posix()})" for p in figures]

    lines += ["", "## Cells", ""]
    tasks = list(dict.fromkeys(_task(e) for r in records.values() for e in r["evaluation"]))
    head = ["cell", *sweep.axes, "episodes", "env steps", "train success", *tasks, "wall s", "starts"]
    lines += ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for cell in sweep.cells:
        r = records.get(cell.name)
        values = [_short(cell.axes[k]) for k in sweep.axes]
        if r is None:
            status = failed.get(f"cell {cell.name}", "not run")
            lines.append(
                "| " + " | ".join([cell.name, *values, status[:60]] + [""] * (len(head) - len(values) - 2)) + " |"
            )
            continue
        success = {_task(e): _pct(e["success"]) for e in r["evaluation"]}
        t = r["train"]
        row = [cell.name, *values, str(t["episodes"]), str(t["env_steps"]), _pct(t["success_last_100"])]
        row += [success.get(task, "-") for task in tasks]
        row += [f"{t['wall_seconds']:.0f}", str(len(r["attempts"]))]
        lines.append("| " + " | ".join(row) + " |")

    if references:
        lines += ["", "## References", "", "Registered planners on the same tasks and test seeds (success in %)."]
        ref_tasks = list(dict.fromkeys(_task(e) for r in references.values() for e in r["evaluation"]))
        lines += ["", "| reference | planner | scenario overrides | " + " | ".join(ref_tasks) + " |"]
        lines.append("|" + "---|" * (3 + len(ref_tasks)))
        for ref in sweep.references:
            r = references.get(ref.name)
            if r is None:
                continue
            success = {_task(e): _pct(e["success"]) for e in r["evaluation"]}
            overrides = ", ".join(f"{k}={_short(v)}" for k, v in ref.overrides.items())
            lines.append(
                f"| {ref.name} | {ref.planner} | {overrides} | "
                + " | ".join(success.get(t, "-") for t in ref_tasks)
                + " |"
            )
    lines += ["", "Per-episode results: `cells/<cell>/evaluation.json`, `references/<name>/evaluation.json`."]
    return lines


def _figures(out: Path, sweep: Sweep, records: dict, greedy: dict, aggregates: dict) -> list[Path]:
    from matplotlib.figure import Figure

    from marl_nav.plotting import save_figure

    folder, written = out / "figures", []
    curves = _training_curves(out, sweep, records)
    if curves:
        written.append(save_figure(curves, folder / "training_curves.png"))
    if greedy:
        from rliable import plot_utils

        profiles, bands = performance_profiles(greedy)
        fig = Figure(figsize=(6.4, 3.8), layout="constrained")
        ax = fig.subplots()
        plot_utils.plot_performance_profiles(
            profiles,
            TAUS,
            performance_profile_cis=bands,
            ax=ax,
            xlabel=r"greedy success rate $\tau$",
            ylabel=r"fraction of (seed, task) with success $> \tau$",
            labelsize="medium",
            ticklabelsize="small",
        )
        ax.legend(fontsize="small", loc="lower left")
        ax.set_title("performance profiles: greedy success over every (seed, task) of a group", fontsize="medium")
        written.append(save_figure(fig, folder / "performance_profile.png"))
        written.append(_interval_figure(folder / "aggregates.png", aggregates["greedy_success"]))
    return written


def _interval_figure(path: Path, estimates: dict[str, dict]) -> Path:
    """rliable's interval plot of IQM and mean greedy success per group (a pyplot figure, closed after)."""
    import matplotlib.pyplot as plt
    from rliable import plot_utils

    from marl_nav.plotting import save_figure

    points = {k: np.array([100 * v[m]["value"] for m in METRICS]) for k, v in estimates.items()}
    intervals = {
        k: np.array([[100 * v[m]["lo"] for m in METRICS], [100 * v[m]["hi"] for m in METRICS]])
        for k, v in estimates.items()
    }
    fig, axes = plot_utils.plot_interval_estimates(
        points,
        intervals,
        metric_names=[f"{m} greedy success (%)" for m in METRICS],
        xlabel="",
        row_height=max(0.6, 2.4 / len(points)),
        subfigure_width=4.0,
    )
    try:
        for ax in np.atleast_1d(axes):
            ax.set_xlim(-2, 102)
            ax.tick_params(labelsize="medium")
            ax.title.set_fontsize("large")
        fig.tight_layout()
        return save_figure(fig, path)
    finally:
        plt.close(fig)


def _training_curves(out: Path, sweep: Sweep, records: dict):
    """Success rate (100-episode moving average) against episode, every finished cell, one colour per group."""
    from matplotlib.figure import Figure

    from marl_nav.rl.plots import moving_average
    from marl_nav.rl.train import EpisodeLog

    cells = [c for c in sweep.cells if c.name in records]
    if not cells:
        return None
    fig = Figure(figsize=(7.0, 3.8), layout="constrained")
    ax = fig.subplots()
    labels = list(dict.fromkeys(group_label(sweep, c) for c in cells))
    colors = {label: f"C{i % 10}" for i, label in enumerate(labels)}
    for cell in cells:
        rows = EpisodeLog.read(cell_folder(out, cell) / "log.csv")
        if not rows:
            continue
        label = group_label(sweep, cell)
        success = moving_average(np.array([r["success"] for r in rows]))
        ax.plot(np.arange(1, len(rows) + 1), 100 * success, color=colors[label], alpha=0.7, linewidth=1, label=label)
    handles, names = ax.get_legend_handles_labels()
    unique = dict(zip(names, handles, strict=True))
    ax.legend(unique.values(), unique.keys(), fontsize="small", loc="upper left", bbox_to_anchor=(1.01, 1.0))
    ax.set_xlabel("episode")
    ax.set_ylabel("training success, last 100 episodes (%)")
    ax.set_ylim(-2, 102)
    ax.grid(alpha=0.3)
    return fig
