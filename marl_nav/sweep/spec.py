"""Sweep files: a grid of trainings, each followed by an evaluation (docs/sweeps.md).

```toml
name = "presets-speeds"
description = "Two presets at two obstacle speeds, five seeds each."

[axes]                  # every list is an axis; the cells are the cross product of all of them
preset = ["paper", "improved"]
seed = "0-4"            # integers: a list, or a range string "0-4" / "0-2,7"
speed = [1, 2]          # a scenario override: obstacle speed in training and in the evaluation

[train]                 # the same for every cell: TrainConfig fields and scenario overrides
episodes = 300
eval_episodes = 0

[evaluation]            # after each training (optional)
planners = ["trained", "astar"]   # "trained": the cell's own run; others: registered planners
scenarios = ["A", "B", "C", "D"]
episodes = 100
```

A key of `[axes]` or `[train]` is a field of `marl_nav.rl.config.TrainConfig` (preset, seed, lr,
episodes, scenario, ...) or, if it is none, a scenario override (`marl_nav.scenario.OVERRIDES`:
speed, lidar_range, rewards, ...), which lands in the config's `scenario_overrides`. Nothing here
knows a preset: a preset is a value of the `preset` field like any other.

Every problem is a `SweepError`, one line naming the file and the field.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import re
import tomllib
from dataclasses import MISSING, asdict, dataclass, field, fields
from pathlib import Path
from typing import Any

from marl_nav.rl.config import PRESETS, TrainConfig, preset
from marl_nav.scenario import MAX_SPEED, OVERRIDES, Scenario, ScenarioError, load_scenario

TRAINED = "trained"  # the planner name that stands for the cell's own trained run
WEIGHTS = ("best", "final")  # which weights "trained" plays: best_model.pt (if selected) or model.pt
DEFAULT_SCENARIOS = ("A", "B", "C", "D")
DEFAULT_EPISODES = 100
_TOP = {"name", "description", "axes", "train", "evaluation"}
_EVALUATION = {"planners", "scenarios", "episodes", "speeds", "weights", "planner_args"}
_CONFIG_FIELDS = {f.name: f for f in fields(TrainConfig)}
_SCENARIO_FIELDS = {f.name: f for f in fields(Scenario)}


class SweepError(ValueError):
    """A malformed sweep file; the message names the file and the field."""


@dataclass(frozen=True)
class Evaluation:
    """What every cell plays after its training, on the frozen test seeds (docs/evaluation.md)."""

    planners: tuple[str, ...] = (TRAINED,)
    scenarios: tuple[str, ...] = DEFAULT_SCENARIOS
    episodes: int = DEFAULT_EPISODES
    speeds: tuple[int, ...] | None = None  # None: each scenario's own speed, after the cell's overrides
    weights: str = "best"
    planner_args: dict[str, dict] = field(default_factory=dict)

    def as_dict(self) -> dict:
        return json.loads(json.dumps(asdict(self)))


@dataclass(frozen=True)
class TrainingCell:
    """One training run of the grid and its evaluation."""

    name: str  # folder name under DIR/cells/, from the cell's values on the varying axes
    axes: dict[str, Any]  # the cell's value on every axis, in the file's order
    config: TrainConfig

    @property
    def group(self) -> tuple:
        """Cells of one group differ only in their seed (what cross-seed aggregates pool)."""
        return tuple((k, json.dumps(v, sort_keys=True)) for k, v in self.axes.items() if k != "seed")


@dataclass(frozen=True)
class ReferenceCell:
    """A registered planner evaluated once per distinct set of scenario overrides of the cells it serves."""

    name: str  # folder name under DIR/references/
    planner: str
    planner_args: dict
    overrides: dict  # the scenario overrides of the runs it stands beside (`marl_nav.rl.config.scenario_overrides`)
    cells: tuple[str, ...]  # the training cells it serves


@dataclass
class Sweep:
    source: str
    name: str
    description: str
    axes: dict[str, list]  # every axis with its values, in the file's order
    fixed: dict[str, Any]  # the [train] table
    evaluation: Evaluation | None
    cells: list[TrainingCell]
    references: list[ReferenceCell]

    @property
    def varying(self) -> list[str]:
        """Axes with more than one value."""
        return [k for k, v in self.axes.items() if len(v) > 1]


def load_sweep(path: str | Path) -> Sweep:
    path = Path(path)
    if not path.is_file():
        what = "is a directory" if path.is_dir() else "file not found"
        raise SweepError(f"{path}: {what}; give a sweep .toml file (docs/sweeps.md)")
    try:
        text = path.read_text(encoding="utf-8-sig")
    except (OSError, UnicodeDecodeError) as err:
        raise SweepError(f"{path}: cannot read: {err}") from None
    return parse_sweep(text, source=str(path), default_name=path.stem, base=path.parent)


def parse_sweep(text: str, source: str = "<memory>", default_name: str = "sweep", base: str | Path = ".") -> Sweep:
    """Parse and check a sweep file: every cell's config and scenarios are built before any work.

    Relative paths of scenario files (`*.toml`) and obstacle policies (`*.pt`) are read from `base`,
    the sweep file's folder, and stored absolute in each cell's config.
    """
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise SweepError(f"{source}: not valid TOML: {err}") from None
    for key, value in doc.items():
        if key not in _TOP:
            raise SweepError(f"{source}: unknown field {key!r}; allowed: {', '.join(sorted(_TOP))}")
        if key in ("axes", "train", "evaluation") and not isinstance(value, dict):
            raise SweepError(f"{source}: field {key!r}: must be a table [{key}]")
        if key in ("name", "description") and not isinstance(value, str):
            raise SweepError(f"{source}: field {key!r}: must be a string, got {value!r}")
    name = doc.get("name", default_name)
    if not re.fullmatch(r"[A-Za-z0-9._+-]+", name):
        raise SweepError(f"{source}: field 'name': {name!r} must be letters, digits and . _ + - only")

    axes = {k: _axis_values(source, f"axes.{k}", k, v) for k, v in doc.get("axes", {}).items()}
    fixed = {k: _value(source, f"train.{k}", k, v) for k, v in doc.get("train", {}).items()}
    for key in fixed:
        if key in axes:
            raise SweepError(f"{source}: field 'train.{key}': is also an axis; give it in one place")
    base = Path(base)
    evaluation = _evaluation(source, doc["evaluation"], base) if "evaluation" in doc else None

    cells = _cells(source, axes, fixed, base)
    _check_scenarios(source, cells, fixed, evaluation)
    references = _references(cells, evaluation)
    return Sweep(source, name, doc.get("description", ""), axes, fixed, evaluation, cells, references)


# ---------------------------------------------------------------------------------------------
# keys and values


def _allowed_keys() -> str:
    scenario = sorted(OVERRIDES - set(_CONFIG_FIELDS))
    return f"a TrainConfig field ({', '.join(_CONFIG_FIELDS)}) or a scenario override ({', '.join(scenario)})"


def _check_key(source: str, where: str, key: str) -> None:
    if key not in _CONFIG_FIELDS and key not in OVERRIDES:
        raise SweepError(f"{source}: unknown field {where!r}; allowed: {_allowed_keys()}")


def _kind(key: str) -> type | None:
    """The Python type a key's values must have (None: checked by the scenario loader)."""
    if key in _CONFIG_FIELDS:
        f = _CONFIG_FIELDS[key]
        default = f.default if f.default is not MISSING else f.default_factory()
        return type(default)
    return {"int": int, "bool": bool, "str": str, "float": float}.get(str(_SCENARIO_FIELDS[key].type))


def _value(source: str, where: str, key: str, value: Any) -> Any:
    """One value of `key`, type-checked (lists become tuples for tuple fields)."""
    _check_key(source, where, key)
    kind = _kind(key)
    names = {
        int: "an integer",
        float: "a number",
        bool: "true/false",
        str: "a string",
        tuple: "a list",
        dict: "a table",
    }
    if kind is float and type(value) is int:
        return float(value)
    if kind is tuple and isinstance(value, list):
        default = _CONFIG_FIELDS[key].default
        element = type(default[0]) if default else str
        if value and all(type(v) is element or (element is float and type(v) is int) for v in value):
            return tuple(element(v) for v in value)
        plural = {int: "integers", float: "numbers", str: "strings"}[element]
        raise SweepError(f"{source}: field {where!r}: must be a non-empty list of {plural}, got {value!r}")
    if kind is not None and type(value) is not kind:
        raise SweepError(f"{source}: field {where!r}: must be {names.get(kind, kind.__name__)}, got {value!r}")
    if key == "preset" and value not in PRESETS:
        raise SweepError(f"{source}: field {where!r}: unknown preset {value!r}; allowed: {', '.join(PRESETS)}")
    return value


def _axis_values(source: str, where: str, key: str, value: Any) -> list:
    """An axis: a list of values, one value, or for an integer key a range string such as "0-4,7"."""
    _check_key(source, where, key)
    if isinstance(value, str) and _kind(key) is int:
        value = parse_int_ranges(value, f"{source}: field {where!r}")
    elif not isinstance(value, list) or (_kind(key) is tuple and value and not isinstance(value[0], list)):
        value = [value]  # one value (a list field's single value is itself a list)
    if not value:
        raise SweepError(f"{source}: field {where!r}: an axis needs at least one value")
    values = [_value(source, f"{where}[{i}]", key, v) for i, v in enumerate(value)]
    keys = [json.dumps(v, sort_keys=True) for v in values]
    if len(set(keys)) != len(keys):
        raise SweepError(f"{source}: field {where!r}: a value appears twice in {value!r}")
    return values


def parse_int_ranges(text: str, where: str) -> list[int]:
    """`"0-4"` -> [0, 1, 2, 3, 4]; `"0-2,7"` -> [0, 1, 2, 7]; in the given order, without repeats."""
    values: list[int] = []
    for part in text.split(","):
        lo, sep, hi = part.strip().partition("-")
        try:
            a, b = (int(lo), int(hi)) if sep else (int(lo), int(lo))
        except ValueError:
            raise SweepError(f"{where}: {text!r} is not a list of integers or ranges like 0-4") from None
        if a > b or a < 0:
            raise SweepError(f"{where}: {part.strip()!r}: a range is low-high with 0 <= low <= high")
        values += [v for v in range(a, b + 1) if v not in values]
    return values


def resolve_path(value: str, base: Path) -> str:
    """A relative scenario (.toml) or policy (.pt) path read from `base`, made absolute; names stay names."""
    path = Path(value)
    if path.suffix in (".toml", ".pt") and not path.is_absolute():
        return str((base / path).resolve())
    return value


def _evaluation(source: str, table: dict, base: Path) -> Evaluation:
    from marl_nav.policies.registry import PLANNERS, make_planner

    for key in table:
        if key not in _EVALUATION:
            raise SweepError(f"{source}: unknown field 'evaluation.{key}'; allowed: {', '.join(sorted(_EVALUATION))}")

    def names(key: str, default: tuple) -> tuple[str, ...]:
        value = table.get(key, list(default))
        if not (isinstance(value, list) and value and all(isinstance(v, str) for v in value)):
            raise SweepError(f"{source}: field 'evaluation.{key}': must be a non-empty list of names, got {value!r}")
        if len(set(value)) != len(value):
            raise SweepError(f"{source}: field 'evaluation.{key}': a name appears twice in {value!r}")
        return tuple(value)

    planners = names("planners", (TRAINED,))
    scenarios = tuple(resolve_path(name, base) for name in names("scenarios", DEFAULT_SCENARIOS))
    known = [TRAINED, *sorted(PLANNERS)]
    for planner in planners:
        if planner not in known:
            raise SweepError(
                f"{source}: field 'evaluation.planners': unknown planner {planner!r}; allowed: {', '.join(known)}"
            )
    episodes = table.get("episodes", DEFAULT_EPISODES)
    if type(episodes) is not int or not 1 <= episodes <= 1_000_000:
        raise SweepError(f"{source}: field 'evaluation.episodes': must be an integer in 1..1000000, got {episodes!r}")
    speeds = table.get("speeds")
    if speeds is not None:
        where = f"{source}: field 'evaluation.speeds'"
        speeds = parse_int_ranges(speeds, where) if isinstance(speeds, str) else speeds
        if not (isinstance(speeds, list) and speeds and all(type(s) is int and 1 <= s <= MAX_SPEED for s in speeds)):
            raise SweepError(
                f"{where}: must be integers in 1..{MAX_SPEED} (a list or a range like 1-6), got {speeds!r}"
            )
        speeds = tuple(speeds)
    weights = table.get("weights", "best")
    if weights not in WEIGHTS:
        raise SweepError(f"{source}: field 'evaluation.weights': {weights!r}; allowed: {', '.join(WEIGHTS)}")
    planner_args = table.get("planner_args", {})
    if not isinstance(planner_args, dict):
        raise SweepError(
            f"{source}: field 'evaluation.planner_args': must be a table of tables, e.g. dwa = {{horizon = 3}}"
        )
    for planner, kwargs in planner_args.items():
        where = f"{source}: field 'evaluation.planner_args.{planner}'"
        if planner not in planners or planner == TRAINED:
            others = [p for p in planners if p != TRAINED]
            raise SweepError(f"{where}: not a listed reference planner; allowed: {', '.join(others) or 'none'}")
        if not isinstance(kwargs, dict):
            raise SweepError(f"{where}: must be a table of keyword arguments, got {kwargs!r}")
        try:
            make_planner(planner, **kwargs)  # a wrong keyword fails here, before any training
        except (ValueError, TypeError, FileNotFoundError) as err:
            raise SweepError(f"{where}: {err}") from None
    return Evaluation(planners, scenarios, episodes, speeds, weights, planner_args)


# ---------------------------------------------------------------------------------------------
# the grid


def _slug(value: Any) -> str:
    """A folder-name part for a value: the value itself when it is plain, else a clean form + a short hash."""
    text = value if isinstance(value, str) else json.dumps(value, separators=(",", ":"), sort_keys=True)
    clean = re.sub(r"[^A-Za-z0-9._+]+", "-", text).strip("-") or "x"
    if clean != text:
        clean += "-" + hashlib.sha1(text.encode()).hexdigest()[:6]
    return clean


def _cells(source: str, axes: dict[str, list], fixed: dict[str, Any], base: Path) -> list[TrainingCell]:
    varying = [k for k, v in axes.items() if len(v) > 1]
    cells, names = [], {}
    for combo in itertools.product(*axes.values()):
        values = dict(zip(axes, combo, strict=True))
        name = "_".join(f"{k}-{_slug(values[k])}" for k in varying) or "run"
        config = _config(source, values, fixed, base)
        if name in names:
            raise SweepError(f"{source}: cells {names[name]} and {values} get the same folder name {name!r}")
        names[name] = values
        cells.append(TrainingCell(name, values, config))
    return cells


def _config(source: str, values: dict, fixed: dict, base: Path) -> TrainConfig:
    """The TrainConfig of one cell: its preset's values, then [train], then its axis values."""
    given = fixed | values
    for key in ("scenario", "obstacle_policy"):
        if key in given:
            given[key] = resolve_path(given[key], base)
    if "eval_scenarios" in given:
        given["eval_scenarios"] = tuple(resolve_path(name, base) for name in given["eval_scenarios"])
    where = {k: f"train.{k}" for k in fixed} | {k: f"axes.{k}" for k in values}
    config = {k: v for k, v in given.items() if k in _CONFIG_FIELDS and k != "preset"}
    overrides = {k: v for k, v in given.items() if k not in _CONFIG_FIELDS}
    if overrides:
        config["scenario_overrides"] = dict(config.get("scenario_overrides", {})) | overrides
    try:
        return preset(given.get("preset", "paper"), **config)
    except ValueError as err:
        named = re.search(r"config field '(\w+)'", str(err))
        cell = f" (cell {_cell_text(values)})" if values else ""
        if named and named[1] in where:
            raise SweepError(f"{source}: field {where[named[1]]!r}{cell}: {err}") from None
        hint = f"; {named[1]} is the preset's value: set it in [train] or [axes]" if named else ""
        raise SweepError(f"{source}: fields {', '.join(where.values())}{cell}: {err}{hint}") from None


def _cell_text(values: dict) -> str:
    return ", ".join(f"{k}={v!r}" for k, v in values.items())


def _check_scenarios(source: str, cells: list[TrainingCell], fixed: dict, evaluation: Evaluation | None) -> None:
    """Load every scenario a cell trains or is evaluated on, with its overrides (each distinct one once).

    An error names the file's fields that shaped the failing scenario: its name, or the overrides
    when the scenario loads without them.
    """
    from marl_nav.rl.config import scenario_overrides

    seen = set()
    for cell in cells:
        overrides = scenario_overrides(cell.config)
        where = {k: f"train.{k}" for k in fixed} | {k: f"axes.{k}" for k in cell.axes}
        shaping = [where[k] for k in where if k not in _CONFIG_FIELDS or k in ("max_steps", "diagonals")]
        names = [(where.get("scenario", "train.scenario"), cell.config.scenario)]
        names += [("evaluation.scenarios", s) for s in (evaluation.scenarios if evaluation else ())]
        names += [
            (where.get("eval_scenarios", "train.eval_scenarios"), s)
            for s in (cell.config.eval_scenarios if cell.config.eval_episodes else ())
        ]
        for origin, name in names:
            key = (name, json.dumps(overrides, sort_keys=True))
            if key in seen:
                continue
            seen.add(key)
            try:
                load_scenario(name, **overrides)
            except ScenarioError as err:
                try:
                    load_scenario(name)
                    culprits = shaping or [origin]  # it loads as it is: the overrides broke it
                except ScenarioError:
                    culprits = [origin]
                label = "field" if len(culprits) == 1 else "fields"
                cell_text = f" (cell {_cell_text(cell.axes)})" if cell.axes else ""
                raise SweepError(f"{source}: {label} {', '.join(map(repr, culprits))}{cell_text}: {err}") from None


def _references(cells: list[TrainingCell], evaluation: Evaluation | None) -> list[ReferenceCell]:
    """One reference cell per (registered planner, distinct scenario overrides of the cells)."""
    from marl_nav.rl.config import scenario_overrides

    if evaluation is None:
        return []
    contexts: dict[str, tuple[dict, list[str]]] = {}
    for cell in cells:
        overrides = scenario_overrides(cell.config)
        contexts.setdefault(json.dumps(overrides, sort_keys=True), (overrides, []))[1].append(cell.name)
    varying = sorted(
        {k for o, _ in contexts.values() for k in o if len({json.dumps(c.get(k)) for c, _ in contexts.values()}) > 1}
    )
    references = []
    for planner in evaluation.planners:
        if planner == TRAINED:
            continue
        for overrides, served in contexts.values():
            label = "_".join(f"{k}-{_slug(overrides.get(k))}" for k in varying)
            references.append(
                ReferenceCell(
                    name=f"{planner}_{label}" if label else planner,
                    planner=planner,
                    planner_args=dict(evaluation.planner_args.get(planner, {})),
                    overrides=overrides,
                    cells=tuple(served),
                )
            )
    return references
