"""Console output: Rich when it is installed (``phforce[sim]``), plain lines otherwise.

``Console``, ``Table``, ``escape`` and :func:`progress` are Rich's when Rich imports. Without it
they are :class:`PlainConsole` (markup stripped, a table as aligned columns, a status or a rule as
one line), :class:`PlainTable` and :class:`PlainProgress` (a line when a task starts and one when
it completes), so every command that does not need another extra prints the same text without
Rich.
"""

from __future__ import annotations

import re
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from typing import IO, TYPE_CHECKING, Any

#: Rich's markup tag: backslashes, then ``[`` a tag name ``]`` (rich.markup.RE_TAGS)
_TAG = re.compile(r"(\\*)(\[[a-z#/@][^[]*?])")


def plain_escape(text: str) -> str:
    """``text`` with every markup-like ``[...]`` escaped, as rich.markup.escape does."""
    out = _TAG.sub(lambda m: f"{m.group(1)}{m.group(1)}\\{m.group(2)}", text)
    return out + "\\" if out.endswith("\\") and not out.endswith("\\\\") else out


def strip_markup(text: str) -> str:
    """``text`` as Rich would show it, without styles: tags removed, escaped brackets kept."""

    def one(m: re.Match[str]) -> str:
        slashes = len(m.group(1))
        return "\\" * (slashes // 2) + (m.group(2) if slashes % 2 else "")

    return _TAG.sub(one, text)


class PlainTable:
    """A table printed as a title line and columns separated by two spaces."""

    def __init__(self, *headers: str, title: str | None = None, **_style: Any) -> None:
        self.title = title
        self.headers: list[str] = list(headers)
        self.right: list[bool] = [False] * len(headers)
        self.rows: list[list[str]] = []

    def add_column(self, header: str = "", justify: str = "left", **_style: Any) -> None:
        """A column; ``justify="right"`` right-aligns it."""
        self.headers.append(header)
        self.right.append(justify == "right")

    def add_row(self, *cells: object, **_style: Any) -> None:
        """A row of cells (Rich markup stripped)."""
        self.rows.append([strip_markup(str(c)) for c in cells])

    def lines(self) -> list[str]:
        """The table's lines."""
        rows = [[strip_markup(h) for h in self.headers], *self.rows]
        widths = [
            max(len(r[i]) if i < len(r) else 0 for r in rows) for i in range(len(self.headers))
        ]

        def fmt(row: list[str]) -> str:
            cells = [
                (c.rjust(w) if right else c.ljust(w))
                for c, w, right in zip(row, widths, self.right, strict=False)
            ]
            return "  ".join(cells).rstrip()

        out = [strip_markup(self.title)] if self.title else []
        out += [fmt(rows[0]), "  ".join("-" * w for w in widths), *map(fmt, rows[1:])]
        return out


class _PlainStatus:
    """What :meth:`PlainConsole.status` returns: ``update`` prints the new message."""

    def __init__(self, console: PlainConsole) -> None:
        self.console = console

    def update(self, status: str, **_style: Any) -> None:
        """Print the new status as a line."""
        self.console.print(f"... {status}")


class PlainConsole:
    """The part of rich.console.Console that phforce uses, printing plain text."""

    def __init__(
        self,
        file: IO[str] | None = None,
        stderr: bool = False,
        quiet: bool = False,
        **_style: Any,
    ) -> None:
        self._file = file
        self.stderr = stderr
        self.quiet = quiet

    @property
    def file(self) -> IO[str]:
        """The stream written to (stdout or stderr as they are at the time of writing)."""
        if self._file is not None:
            return self._file
        return sys.stderr if self.stderr else sys.stdout

    def print(self, *objects: object, sep: str = " ", end: str = "\n", **_style: Any) -> None:
        """Print ``objects`` (strings with their markup stripped, tables as lines)."""
        if self.quiet:
            return
        parts = [
            "\n".join(o.lines()) if isinstance(o, PlainTable) else strip_markup(str(o))
            for o in objects
        ]
        self.file.write(sep.join(parts) + end)
        self.file.flush()

    def print_json(self, json: str, **_style: Any) -> None:
        """Print a JSON document, indented."""
        import json as _json

        self.print(_json.dumps(_json.loads(json), indent=2))

    def rule(self, title: str = "", **_style: Any) -> None:
        """A heading line."""
        self.print(f"== {title} ==" if title else "=" * 20)

    @contextmanager
    def status(self, status: str, **_style: Any) -> Iterator[_PlainStatus]:
        """Print ``status`` as a line; the context's ``update`` prints further lines."""
        self.print(f"... {status}")
        yield _PlainStatus(self)


class PlainProgress:
    """The part of rich.progress.Progress that phforce uses: a line when a task is added and one
    when it completes (``completed`` reaching ``total``)."""

    def __init__(self, console: PlainConsole | Any) -> None:
        self.console = console
        self.tasks: dict[int, tuple[str, float, bool]] = {}

    def __enter__(self) -> PlainProgress:
        return self

    def __exit__(self, *exc: object) -> None:
        return None

    def add_task(self, description: str, total: float | None = 100.0, **_fields: Any) -> int:
        """A task; prints its description."""
        task = len(self.tasks)
        self.tasks[task] = (description, float(total or 0.0), False)
        self.console.print(f"... {description}")
        return task

    def update(self, task: int, completed: float | None = None, **_fields: Any) -> None:
        """Record progress; prints one line when the task completes."""
        description, total, done = self.tasks[task]
        if completed is not None and not done and completed >= total:
            self.tasks[task] = (description, total, True)
            self.console.print(f"... {description}: done")


if TYPE_CHECKING:
    from rich.console import Console
    from rich.markup import escape
    from rich.table import Table

    HAVE_RICH = True
else:
    try:
        from rich.console import Console
        from rich.markup import escape
        from rich.table import Table

        HAVE_RICH = True
    except ImportError:
        Console, Table, escape = PlainConsole, PlainTable, plain_escape
        HAVE_RICH = False


def progress(console: Console, *, time_left: bool = False) -> Any:
    """A transient progress bar on ``console`` (description, bar, done/total and the elapsed
    time, or the time left with ``time_left``); :class:`PlainProgress` on a plain console."""
    if not HAVE_RICH or isinstance(console, PlainConsole):
        return PlainProgress(console)
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TextColumn,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )

    counts: tuple[Any, ...] = (
        (TimeRemainingColumn(),) if time_left else (MofNCompleteColumn(), TimeElapsedColumn())
    )
    columns = (TextColumn("{task.description}"), BarColumn(), *counts)
    return Progress(*columns, console=console, transient=True)
