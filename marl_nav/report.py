"""Tables of evaluation summaries beside the paper's numbers, and the reproduction's report.md.

The tables are Markdown pipe tables, readable in a terminal as printed by `marl-nav compare` and
`marl-nav stress`, and rendered in `report.md`. Rates are percentages with their Wilson 95%
interval in brackets; mean steps carry a bootstrap 95% interval.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

from marl_nav.stats import fisher_exact

# Paper Table 1: (successes out of 10, mean steps of the successful runs); DQL is our `dqn`.
PAPER_TABLE1 = {
    "A": {"dqn": (10, 29.6), "dwa": (10, 29.2)},
    "B": {"dqn": (10, 31.6), "dwa": (9, 30.4)},
    "C": {"dqn": (10, 32.6), "dwa": (7, 114.666)},
    "D": {"dqn": (9, 31.75), "dwa": (6, 36.1)},
}
# Paper Table 2: DQL successes out of 10 at obstacle speed k x the robot's (map unnamed).
PAPER_TABLE2 = {1: 10, 2: 9, 3: 7, 4: 4, 5: 2, 6: 0}
PAPER_N = 10


def pct(rate: dict) -> str:
    """`98.7% [97.8, 99.3]` from a summary rate entry."""
    if not rate or rate["n"] == 0:
        return "n/a"
    return f"{100 * rate['rate']:.1f}% [{100 * rate['lo']:.1f}, {100 * rate['hi']:.1f}]"


def mean_ci(m: dict | None, digits: int = 1) -> str:
    """`31.2 [30.9, 31.6]` from a summary mean entry; `-` when undefined (no successes)."""
    if not m or m["mean"] is None or (isinstance(m["mean"], float) and math.isnan(m["mean"])):
        return "-"
    return f"{m['mean']:.{digits}f} [{m['lo']:.{digits}f}, {m['hi']:.{digits}f}]"


def _paper1(scenario: str, planner: str) -> tuple[str, str]:
    entry = PAPER_TABLE1.get(scenario, {}).get(planner)
    if entry is None:
        return "", ""
    k, steps = entry
    return f"{k}/{PAPER_N}", f"{steps:g}"


def versus_paper(paper_k: int | None, rate: dict) -> str:
    """Fisher exact two-sided p of our success count against the paper's k/10 ('' without one)."""
    if paper_k is None or not rate or rate["n"] == 0:
        return ""
    p = fisher_exact(paper_k, PAPER_N, rate["k"], rate["n"])
    return "<0.001" if p < 0.001 else f"{p:.3f}"


def _table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> str:
    widths = [max(len(str(h)), *(len(str(r[i])) for r in rows)) for i, h in enumerate(header)]
    line = lambda cells: "| " + " | ".join(str(c).ljust(w) for c, w in zip(cells, widths, strict=True)) + " |"  # noqa: E731
    sep = "|" + "|".join("-" * (w + 2) for w in widths) + "|"
    return "\n".join([line(header), sep, *(line(r) for r in rows)])


def table1(summaries: Sequence[dict], paper: bool = True) -> str:
    """Table 1: one row per (scenario, planner), ours with intervals, the paper's beside (`paper=False`:
    without the paper's columns, for maps it does not have)."""
    header = [
        "map", "planner", "n", "success [95% CI]", "paper", "p", "steps [95% CI]", "paper steps",
        "collision", "timeout", "oracle/steps", "min clear.", "ms/step",
    ]  # fmt: skip
    rows = []
    for s in summaries:
        paper_k, paper_steps = _paper1(s["scenario"], s["planner"])
        p = versus_paper(PAPER_TABLE1.get(s["scenario"], {}).get(s["planner"], (None,))[0], s["success"])
        rows.append([
            s["scenario"], s["planner"], s["episodes"], pct(s["success"]), paper_k, p, mean_ci(s["steps"]), paper_steps,
            pct(s["collision"]), pct(s["timeout"]), mean_ci(s.get("oracle_ratio"), 3),
            mean_ci(s["min_clearance"], 2), f"{s['plan_ms_per_step']:.3f}",
        ])  # fmt: skip
    if not paper:
        keep = [i for i, h in enumerate(header) if h not in ("paper", "p", "paper steps")]
        header, rows = [header[i] for i in keep], [[r[i] for i in keep] for r in rows]
    return _table(header, rows)


def table2(summaries: Sequence[dict]) -> str:
    """Table 2: success against obstacle speed, one column per planner, the paper's DQL beside."""
    planners = list(dict.fromkeys(s["planner"] for s in summaries))
    speeds = sorted({s["speed"] for s in summaries})
    by = {(s["speed"], s["planner"]): s for s in summaries}
    header = ["speed", *(f"{p} success [95% CI]" for p in planners), "paper DQL", "p (dqn)"]
    rows = []
    for k in speeds:
        paper = PAPER_TABLE2.get(k)
        dqn = by.get((k, "dqn"))
        rows.append([
            f"{k}x", *(pct(by[(k, p)]["success"]) if (k, p) in by else "" for p in planners),
            f"{paper}/{PAPER_N}" if paper is not None else "", versus_paper(paper, dqn["success"]) if dqn else "",
        ])  # fmt: skip
    return _table(header, rows)


def table2_details(summaries: Sequence[dict]) -> str:
    """Table 2's cells in full: steps, collisions, timeouts, the oracle ratio and clearance."""
    header = [
        "speed",
        "planner",
        "n",
        "success",
        "steps [95% CI]",
        "collision",
        "timeout",
        "oracle/steps",
        "min clear.",
    ]
    rows = [
        [
            f"{s['speed']}x", s["planner"], s["episodes"], pct(s["success"]), mean_ci(s["steps"]),
            pct(s["collision"]), pct(s["timeout"]), mean_ci(s.get("oracle_ratio"), 3), mean_ci(s["min_clearance"], 2),
        ]
        for s in sorted(summaries, key=lambda s: (s["speed"], s["planner"]))
    ]  # fmt: skip
    return _table(header, rows)


NOTES = """\
How to read the tables. Rates are over n episodes on the frozen test seeds (1_000_000 + i, the
same seeds for every planner of a map and speed), with Wilson 95% intervals; the paper ran 10
episodes per cell, whose Wilson interval at 10/10 is [72.2%, 100%]. `steps` is the mean episode
length over successful episodes (the paper's "average steps") with a bootstrap 95% interval.
`oracle/steps` is the mean of oracle steps / planner steps over the seeds both solved: 1 means
as short as the hindsight-optimal path. The oracle's success rate bounds every planner's from
above on the same seeds. `min clear.` is the mean over episodes of the smallest Manhattan
distance from the robot to a dynamic obstacle (0: they met). `ms/step` is planner time per step.
`p` is the two-sided Fisher exact test of our success count against the paper's k/10: below 0.05,
the difference is more than the paper's 10 episodes explain.
"""


def write_report(
    path: str | Path,
    table1_summaries: Sequence[dict],
    table2_summaries: Sequence[dict],
    meta: dict,
    figures: dict[str, str],
    files: Sequence[str],
    table3_summaries: Sequence[dict] = (),
) -> Path:
    """The reproduction report: setup, Table 1, Table 2, Table 3 (the unseen suite, if given),
    figures (relative paths), result files."""
    from marl_nav.files import atomic_write_text

    oracle_rows = [s for s in table1_summaries if s["planner"] == "oracle"]
    bound = ", ".join(f"{s['scenario']} {pct(s['success'])}" for s in oracle_rows) or "not evaluated"
    lines = [
        "# marl-nav reproduction report",
        "",
        f"Command: `{meta.get('command', 'marl-nav reproduce')}`",
        "",
        "| setting | value |",
        "|---|---|",
        *(f"| {k} | {v} |" for k, v in meta.items() if k != "command"),
        "",
        NOTES,
        "## Table 1: planners on maps A-D (obstacles at the robot's speed)",
        "",
        table1(table1_summaries),
        "",
        f"Oracle bound (hindsight-optimal success on the same seeds): {bound}.",
        "",
        f"## Table 2: success against obstacle speed on map {meta.get('stress scenario', '?')}",
        "",
        table2(table2_summaries),
        "",
        "Details:",
        "",
        table2_details(table2_summaries),
        "",
    ]
    if table3_summaries:
        lines += [
            "## Table 3: the unseen suite (obstacles at the robot's speed)",
            "",
            "The hand-made maps of `scenarios/unseen/` on the test seeds, and `generated`: the training"
            " generator's layouts on the frozen seeds 3_000_000 + i, one episode each (docs/evaluation.md).",
            "",
            table1(table3_summaries, paper=False),
            "",
        ]
    if figures:
        lines += ["## Figures", ""]
        for caption, rel in figures.items():
            lines += [f"**{caption}**", "", f"![{caption}]({rel})", ""]
    if files:
        lines += ["## Files", "", *(f"- [`{f}`]({f})" for f in files), ""]
    return atomic_write_text(path, "\n".join(lines))
