"""The history log: a rolling buffer of the last L records, persisted as JSON Lines.

Each record is written and flushed as soon as it is appended, so a run that crashes or is
killed loses nothing already recorded; :func:`read_history` reads such a file back, skipping a
last line cut off mid-write.
"""

from __future__ import annotations

import json
from collections import deque
from pathlib import Path
from typing import IO, Self

from stepstl.errors import fresh_output
from stepstl.runtime.records import HistoryRecord


class HistoryLog:
    """Rolling in-memory history plus an optional JSON Lines file.

    Args:
        length: L, records kept in memory (the file keeps all).
        path: JSON Lines file, or None.
        overwrite: replace an existing file (default: raise
            :class:`~stepstl.errors.OutputExistsError`).
    """

    def __init__(self, length: int, path: str | Path | None = None, *,
                 overwrite: bool = False) -> None:
        self._buffer: deque[HistoryRecord] = deque(maxlen=length)
        self.path = None if path is None else fresh_output(path, overwrite=overwrite)
        self._file: IO[str] | None = None
        if self.path is not None:  # kept open for the run; close() (or the with block) ends it
            self._file = open(self.path, "w", encoding="utf-8")  # noqa: SIM115
        self.count = 0

    def append(self, record: HistoryRecord) -> None:
        """Keep ``record`` (dropping the oldest beyond L) and write it to the file, flushed."""
        self._buffer.append(record)
        self.count += 1
        if self._file is not None:
            self._file.write(json.dumps(record.to_dict(), allow_nan=False) + "\n")
            self._file.flush()

    @property
    def records(self) -> tuple[HistoryRecord, ...]:
        """The last L records, oldest first."""
        return tuple(self._buffer)

    def tail(self, n: int) -> tuple[HistoryRecord, ...]:
        """The last ``n`` records (for a recall context)."""
        return tuple(self._buffer)[-n:] if n > 0 else ()

    def close(self) -> None:
        if self._file is not None:
            self._file.close()
            self._file = None

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def read_history(path: str | Path) -> list[HistoryRecord]:
    """Every complete record of a JSON Lines history file (a torn last line is skipped)."""
    out: list[HistoryRecord] = []
    lines = Path(path).read_text(encoding="utf-8").splitlines()
    for i, line in enumerate(lines):
        if not line.strip():
            continue
        try:
            data = json.loads(line)
        except json.JSONDecodeError:
            if i == len(lines) - 1:  # the write the crash interrupted
                break
            raise
        out.append(HistoryRecord.from_dict(data))
    return out
