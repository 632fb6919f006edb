"""The ``stepstl`` command line: a thin shell over the library.

Each subcommand lives in its own module under ``stepstl.cli`` and exposes
``register(subparsers)``; heavy imports happen inside the command functions so that
``stepstl --help`` stays fast.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from stepstl.errors import StepError

# Modules providing subcommands, in the order they appear in --help.
_COMMAND_MODULES = ("stepstl.cli.plan", "stepstl.cli.monitor", "stepstl.cli.spec",
                    "stepstl.cli.run", "stepstl.cli.sim")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="stepstl",
        description="Language-conditioned robot planning with Signal Temporal Logic.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    for name in _COMMAND_MODULES:
        try:
            module = importlib.import_module(name)
        except ModuleNotFoundError as exc:
            if exc.name == name:  # the command module itself is not part of this build
                continue
            raise
        module.register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except StepError as exc:
        print(f"stepstl: error: {exc}", file=sys.stderr)
        return 2
    except BrokenPipeError:  # output piped into `head` and friends: stop quietly
        import os

        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 1


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
