"""The `marl-nav` command line. Each sub-command lives in `marl_nav/commands/<name>.py` and
defines `add_parser(subparsers)` (which sets `func`) so this file stays a thin dispatcher."""

from __future__ import annotations

import argparse
import importlib
import os
import sys

# Modules under marl_nav.commands, in the order their sub-commands appear in --help.
COMMANDS = ["scenarios", "simulate", "train", "train_obstacles", "sweep", "compare", "stress", "render", "reproduce"]


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="marl-nav",
        description="Robot navigation among moving obstacles on a grid: simulate, train, evaluate, reproduce.",
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name in COMMANDS:
        importlib.import_module(f"marl_nav.commands.{name}").add_parser(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    from marl_nav.scenario import ScenarioError

    args = build_parser().parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except (ScenarioError, FileNotFoundError, ValueError) as err:
        # user errors: one clear line, no traceback
        print(f"marl-nav {args.command}: error: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"marl-nav {args.command}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        # output piped into a reader that quit early (`| head`): not an error of ours
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 0


if __name__ == "__main__":
    sys.exit(main())
