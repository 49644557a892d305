"""Markdown tables of the reference planners with 4 and with 5 actions, from the harness's result files.

Reads the `table1.json` (`marl-nav compare`), `table2.json` (`marl-nav stress`) and `unseen.json`
(`marl-nav compare --suite unseen`) files it is given, keys every cell by (map, speed, planner,
action set; the action set from the file's meta), and prints one row per map (or per speed with
`--rows speed`) and planner: success with its Wilson 95 % interval, collision and timeout rates
and the mean steps of the successful episodes, for 4 and for 5 actions side by side, and the
change of the success rate. A cell that no file holds is printed as "not measured", so a partial
table says so; nothing is computed here that the harness did not write, except the difference
of two rates. `--compact` prints success only, one row per planner and one column per map or
speed, "4 actions / 5 actions" in each cell ("-": not measured).

    python scripts/reference_tables.py results/t1-a4/table1.json results/t1-a5/table1.json
    python scripts/reference_tables.py --rows speed --scenario B results/t2-a*/table2.json
    python scripts/reference_tables.py results/un-a*/unseen.json
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

PLANNERS = ("astar-beams", "astar", "dwa", "hindsight", "oracle")
ACTION_SETS = (4, 5)


def load_cells(paths: list[Path]) -> dict[tuple[str, int, str, int], dict]:
    """Every cell of the files, keyed by (scenario, speed, planner, actions); a later file wins."""
    cells = {}
    for path in paths:
        data = json.loads(path.read_text())
        actions = int(data["meta"].get("actions", 4))
        for cell in data["cells"]:
            cells[cell["scenario"], int(cell.get("speed", 1)), cell["planner"], actions] = cell
    return cells


def rate(stat: dict, interval: bool = True) -> str:
    text = f"{100 * stat['rate']:.1f}"
    return f"{text} [{100 * stat['lo']:.1f}, {100 * stat['hi']:.1f}]" if interval else text


def columns(cell: dict | None) -> list[str]:
    if cell is None:
        return ["not measured", "", "", ""]
    steps = cell["steps"]["mean"]
    return [
        rate(cell["success"]),
        rate(cell["collision"], interval=False),
        rate(cell["timeout"], interval=False),
        "-" if steps is None else f"{steps:.1f}",
    ]


def table(cells: dict, rows: list[tuple[str, int]], row_label: str, planners: tuple[str, ...]) -> str:
    head = ["speed" if row_label == "speed" else "map", "planner"]
    for a in ACTION_SETS:
        head += [f"success, {a} actions [95% CI]", f"coll. {a}", f"timeout {a}", f"steps {a}"]
    head.append("5 - 4 (points)")
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for scenario, speed in rows:
        for planner in planners:
            by_actions = [cells.get((scenario, speed, planner, a)) for a in ACTION_SETS]
            if all(c is None for c in by_actions):
                continue
            label = f"{speed}x" if row_label == "speed" else scenario
            row = [label, planner]
            for cell in by_actions:
                row += columns(cell)
            four, five = by_actions
            diff = (
                ""
                if four is None or five is None
                else f"{100 * (five['success']['rate'] - four['success']['rate']):+.1f}"
            )
            lines.append("| " + " | ".join(row + [diff]) + " |")
    return "\n".join(lines)


def compact(cells: dict, rows: list[tuple[str, int]], row_label: str, planners: tuple[str, ...]) -> str:
    """One row per planner, one column per map or speed: success with 4 actions / with 5 actions."""
    names = [f"{k}x" if row_label == "speed" else s for s, k in rows]
    lines = ["| planner | " + " | ".join(names) + " |", "|" + "---|" * (len(names) + 1)]
    for planner in planners:
        row = []
        for scenario, speed in rows:
            by_actions = [cells.get((scenario, speed, planner, a)) for a in ACTION_SETS]
            row.append(" / ".join("-" if c is None else rate(c["success"], interval=False) for c in by_actions))
        if any(r != "-" + " / -" * (len(ACTION_SETS) - 1) for r in row):
            lines.append(f"| {planner} | " + " | ".join(row) + " |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("files", type=Path, nargs="+", help="table1.json, table2.json or unseen.json files")
    parser.add_argument(
        "--rows", choices=("scenario", "speed"), default="scenario", help="one row per map or per speed"
    )
    parser.add_argument("--scenario", default="B", help="with --rows speed: the map (default B)")
    parser.add_argument(
        "--compact", action="store_true", help="success only: a row per planner, '4 actions / 5 actions' per cell"
    )
    parser.add_argument("--planners", default=",".join(PLANNERS), help="comma-separated, in row order")
    args = parser.parse_args(argv)
    cells = load_cells(args.files)
    planners = tuple(args.planners.split(","))
    if args.rows == "speed":
        speeds = sorted({k for s, k, _, _ in cells if s == args.scenario})
        rows = [(args.scenario, k) for k in speeds]
    else:
        rows = [(s, 1) for s in sorted({s for s, k, _, _ in cells if k == 1})]
    print((compact if args.compact else table)(cells, rows, args.rows, planners))


if __name__ == "__main__":
    main()
