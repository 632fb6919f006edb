"""The project's one exception tree.

Every error raised on purpose by stepstl derives from :class:`StepError` and also from the
builtin exception a caller would naturally catch (``ValueError`` for bad values, ``KeyError``
for registry misses, ``ImportError`` for missing optional dependencies). Messages say what was
expected, what was received and what to do next.
"""

from __future__ import annotations

from collections.abc import Iterable


class StepError(Exception):
    """Root of every exception stepstl raises on purpose."""


class FormulaError(StepError, ValueError):
    """An STL formula was built with invalid parts (bad interval, bad threshold, ...)."""


class StlSyntaxError(FormulaError):
    """STL text could not be parsed.

    Attributes:
        text: the full input text.
        line: 1-based line of the error.
        column: 1-based column of the error.
        excerpt: the offending line with a caret under the column.
        hint: what to do about it.
    """

    def __init__(self, message: str, *, text: str, line: int, column: int, hint: str) -> None:
        self.text = text
        self.line = line
        self.column = column
        self.hint = hint
        self.excerpt = caret_excerpt(text, line, column)
        super().__init__(
            f"{message} at line {line}, column {column}:\n{self.excerpt}\nhint: {hint}"
        )


class TraceError(StepError, ValueError):
    """A trace (signal samples) is malformed: empty, ragged, NaN, wrong shape."""


class UnknownSignalError(TraceError, KeyError):
    """A formula refers to a signal the trace does not have."""

    def __str__(self) -> str:  # KeyError would quote the message; keep it readable
        return str(self.args[0]) if self.args else ""


class MonitorError(StepError, ValueError):
    """An online monitor was used in a way it does not support."""


class DependencyNotInstalled(StepError, ImportError):
    """An optional heavy dependency is needed but not installed."""


class RegistryError(StepError, KeyError):
    """A name was looked up in a registry (skills, predicates, backends) and not found."""

    def __str__(self) -> str:
        return str(self.args[0]) if self.args else ""


def caret_excerpt(text: str, line: int, column: int) -> str:
    """Return the ``line``-th line of ``text`` with a caret under ``column`` (both 1-based)."""
    lines = text.splitlines() or [""]
    row = lines[min(max(line, 1), len(lines)) - 1]
    return f"    {row}\n    {' ' * max(column - 1, 0)}^"


def one_of(names: Iterable[str]) -> str:
    """Format a sorted list of valid names for a 'did you mean' message."""
    shown = sorted(set(names))
    return ", ".join(repr(n) for n in shown) if shown else "(none)"


def require_package(module: str, *, extra: str, purpose: str):
    """Import and return ``module``, or raise :class:`DependencyNotInstalled` with an install hint.

    Args:
        module: importable module name, e.g. ``"torch"``.
        extra: the stepstl extra that installs it, e.g. ``"torch"``.
        purpose: what the caller needs it for, for the message.
    """
    import importlib

    try:
        return importlib.import_module(module)
    except ImportError as exc:  # pragma: no cover - exercised only without the extra
        raise DependencyNotInstalled(
            f"{purpose} needs the optional dependency {module!r}, which is not installed; "
            f"install it with: pip install -c constraints.txt -e \".[{extra}]\""
        ) from exc


class ScenarioError(StepError, ValueError):
    """A simulation scenario (YAML) is malformed or cannot be placed (unknown keys, overlaps)."""


class SimError(StepError, RuntimeError):
    """The simulator failed at run time (rendering backend, unstable physics, bad action)."""


class PerceptionError(StepError, ValueError):
    """Perception inputs are malformed (image shapes, intrinsics, empty masks)."""


class SceneError(StepError, ValueError):
    """A scene description is malformed: unknown keys, bad geometry, duplicate names, ..."""


class UnknownEntityError(SceneError, KeyError):
    """A scene was asked for an entity it does not have; the message lists the valid names."""

    def __str__(self) -> str:
        return str(self.args[0]) if self.args else ""


class PredicateError(StepError, ValueError):
    """A predicate was given bad parameters or a robot state of the wrong shape."""


class SpecError(StepError, ValueError):
    """A task specification failed validation or could not be compiled.

    Attributes:
        issues: every problem found (``stepstl.spec.Issue`` records), in document order.
    """

    def __init__(self, message: str, issues: tuple = ()) -> None:
        self.issues = tuple(issues)
        super().__init__(message)


class ControlError(StepError, ValueError):
    """An MPC controller, optimizer or dynamics model was configured or called with bad input."""


class OutputExistsError(StepError, FileExistsError):
    """An output file already exists and overwriting was not asked for."""


class OutputPathError(StepError, OSError):
    """An output path cannot be created or written (below a file, no permission, ...)."""


def fresh_output(path, *, overwrite: bool = False):
    """Return ``path`` as a ``Path`` ready to be written, its folder created.

    Raises:
        OutputExistsError: the file exists and ``overwrite`` is false -- nothing a user saved
            is replaced silently.
    """
    from pathlib import Path

    out = Path(path)
    if out.exists() and not overwrite:
        raise OutputExistsError(
            f"{str(out)!r} already exists; choose another path, delete it, or pass "
            "--force (overwrite=True) to replace it"
        )
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:  # a parent is a file, no permission, read-only file system
        raise OutputPathError(f"cannot create the folder of {str(out)!r}: "
                              f"{exc.strerror or exc}; give a path you can write to") from None
    return out


class RuntimeLoopError(StepError, RuntimeError):
    """The System 1 execution loop was configured or driven wrongly (missing executor, a
    replanning setting without a recall handler, an environment returning bad samples)."""


class PlannerError(StepError, ValueError):
    """System 2 could not produce a usable task spec."""


class FormalizationError(PlannerError):
    """The offline formalizer could not map an instruction onto the catalog.

    Attributes:
        instruction: the instruction as given.
        unmapped: the words (or phrases) it could not map, in order of appearance.
    """

    def __init__(self, message: str, *, instruction: str = "", unmapped: tuple[str, ...] = ()) -> None:
        self.instruction = instruction
        self.unmapped = tuple(unmapped)
        super().__init__(message)


class EntityReferenceError(PlannerError, LookupError):
    """A phrase such as "the red cup" matches no entity of the scene, or several.

    Attributes:
        phrase: the words of the reference.
        candidates: entity names it matched (empty: none).
    """

    def __init__(self, message: str, *, phrase: str = "", candidates: tuple[str, ...] = ()) -> None:
        self.phrase = phrase
        self.candidates = tuple(candidates)
        super().__init__(message)


class LLMError(PlannerError):
    """The language-model endpoint failed: connection, timeout, rate limit or a bad reply."""


class ReplanError(PlannerError):
    """Replanning gave up: the budget is spent or the planner's answers never validated."""


class EvalTaskError(StepError, ValueError):
    """An evaluation task file (``stepstl.eval`` YAML) is malformed or names unknown things."""


class EvalError(StepError, RuntimeError):
    """The evaluation harness cannot run as asked (bad output folder, bad results file)."""
