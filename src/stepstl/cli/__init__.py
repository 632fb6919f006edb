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
from stepstl.textio import printable

# Modules providing subcommands, in the order they appear in --help.
_COMMAND_MODULES = ("stepstl.cli.plan", "stepstl.cli.monitor", "stepstl.cli.spec",
                    "stepstl.cli.run", "stepstl.cli.sim", "stepstl.cli.demos",
                    "stepstl.cli.policy", "stepstl.cli.eval")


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


#: Exit status of an internal error (a bug): distinct from 1 ("issues found / violated /
#: failed") and 2 ("bad input") so scripts do not take a crash for an ordinary failure.
EXIT_INTERNAL = 3


def main(argv: list[str] | None = None) -> int:
    _tolerant_streams()
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except StepError as exc:
        print(f"stepstl: error: {error_text(exc)}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:  # Ctrl-C outside a run's loop (planning, loading): stop quietly
        print("stepstl: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # output piped into `head` and friends: stop quietly
        import os

        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 1
    except OSError as exc:  # the file system refused (disk full, permissions): not a bug
        where = f" {exc.filename!r}" if exc.filename else ""
        print(f"stepstl: error: cannot use{where}: {exc.strerror or exc}; check the path, "
              "its permissions and the free space", file=sys.stderr)
        return 2
    except Exception as exc:  # noqa: BLE001 - the last line of defence: report, do not dump
        print(f"stepstl: internal error: {type(exc).__name__}: "
              f"{_one_line(printable(str(exc)))[:300]}; this is a bug in stepstl, please report "
              f"it with the command line and {_save_traceback(exc)}", file=sys.stderr)
        return EXIT_INTERNAL


def error_text(exc: BaseException) -> str:
    """The message of a bad-input error as the CLI prints it after ``stepstl: error:``.

    One line (a multi-line message, such as a list of issues, is joined), except a formula
    syntax error, which keeps its caret excerpt and hint on the following lines.
    """
    from stepstl.errors import StlSyntaxError

    text = printable(str(exc))
    if isinstance(exc, StlSyntaxError):
        return text
    return _one_line(text)


def _one_line(text: str) -> str:
    return " ".join(part.strip() for part in text.splitlines() if part.strip())


def _tolerant_streams() -> None:
    """Never crash on printing: a lone surrogate (undecodable bytes of an argument) or a
    character the terminal's encoding lacks is written as a backslash escape."""
    for stream in (sys.stdout, sys.stderr):
        reconfigure = getattr(stream, "reconfigure", None)
        if reconfigure is not None:
            try:
                reconfigure(errors="backslashreplace")
            except (ValueError, OSError):  # a detached or closed stream: leave it
                pass


def _save_traceback(exc: BaseException) -> str:
    """Write the traceback to a file for the bug report; return how to refer to it."""
    import tempfile
    import traceback

    try:
        fd, name = tempfile.mkstemp(prefix="stepstl-crash-", suffix=".txt")
        with open(fd, "w", encoding="utf-8", errors="backslashreplace") as f:
            f.write(" ".join(sys.argv) + "\n\n")
            f.write("".join(traceback.format_exception(exc)))
        return f"the traceback saved in {name}"
    except OSError:
        return "the traceback (run it again under python -X faulthandler -m stepstl.cli)"


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
