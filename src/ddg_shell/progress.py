"""Progress bars with an ETA for long work (rich): validation suites and cases, continuation, NEB, MMA.

``bar(description, total)`` returns a bar; ``update(completed, info=...)`` moves it to ``completed`` (out of
``total``, in the caller's unit: parameter distance, evaluations, suites' estimated seconds) and shows the
``info`` text after it; it is drawn from entering its ``with`` block to leaving it.  Bars opened while another is open (a
continuation inside an MMA evaluation inside a validation suite) stack under it in one live display.

The ETA column is ``elapsed * (total - completed) / completed`` since the bar opened, unless the caller sets
its own with ``update(..., eta=seconds)`` (then it counts down from that value until the next update).

Bars are drawn only where they cannot clutter a log: when standard output is a terminal, in the main
process (not in a Dask worker), and unless switched off by ``set_quiet(True)`` (the CLI's ``--quiet``) or
``DDG_SHELL_QUIET=1``.  Otherwise ``bar`` returns a bar whose methods do nothing.  While bars are shown,
``print`` output goes above them.
"""

from __future__ import annotations

import multiprocessing
import os
import sys
import time
from typing import Iterable, Iterator, TypeVar

T = TypeVar("T")

_state = {"quiet": False, "progress": None, "open": 0}


def set_quiet(quiet: bool = True) -> None:
    """Switch every progress bar off (``True``) or back on where a terminal allows (``False``)."""
    _state["quiet"] = bool(quiet)


def enabled() -> bool:
    """Whether a bar opened now would be drawn (module docstring)."""
    if _state["quiet"] or os.environ.get("DDG_SHELL_QUIET", "") not in ("", "0"):
        return False
    if multiprocessing.current_process().name != "MainProcess":
        return False
    isatty = getattr(sys.stdout, "isatty", None)
    return bool(isatty and isatty())


class _SilentBar:
    """The bar returned where bars are off: same methods, no output."""

    def update(self, completed: float | None = None, *, info: str | None = None, eta: float | None = None,
               total: float | None = None) -> None:
        pass

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        pass


class Bar(_SilentBar):
    """A drawn bar (one task of the shared rich display); use ``bar()`` to get one."""

    def __init__(self, description: str, total: float, info: str = ""):
        self._opening = (description, max(float(total), 1e-300), info)
        self._task = None

    def __enter__(self):
        description, total, info = self._opening
        self._progress = _display()
        self._task = self._progress.add_task(description, total=total, info=info, eta=None)
        _state["open"] += 1
        return self

    def update(self, completed=None, *, info=None, eta=None, total=None) -> None:
        """Move to ``completed`` (caller's unit), show ``info``, set an ETA of ``eta`` s from now, change ``total``."""
        if self._task is None:
            return
        fields = {} if info is None else {"info": info}
        if eta is not None:
            fields["eta"] = time.monotonic() + float(eta)
        self._progress.update(self._task, completed=completed, total=total, **fields)

    def __exit__(self, *exc) -> None:
        self._progress.remove_task(self._task)
        self._task = None
        _state["open"] -= 1
        if _state["open"] == 0:
            self._progress.stop()
            _state["progress"] = None


def bar(description: str | None, total: float, info: str = "") -> _SilentBar:
    """A progress bar over ``total`` units (module docstring); a silent one where bars are off or
    ``description`` is None."""
    if description is None or not enabled():
        return _SilentBar()
    return Bar(description, total, info)


def cases(items: Iterable[T], description: str, label=str) -> Iterator[T]:
    """Yield ``items`` under a bar that counts them, showing ``label(item)`` of the one running."""
    items = list(items)
    with bar(description, len(items)) as b:
        for k, item in enumerate(items):
            b.update(k, info=label(item))
            yield item
        b.update(len(items))


def _display():
    """The shared rich ``Progress`` (started on first use, stopped when its last bar closes)."""
    if _state["progress"] is None:
        from rich.progress import BarColumn, Progress, TaskProgressColumn, TextColumn, TimeElapsedColumn

        _state["progress"] = Progress(TextColumn("{task.description}"), BarColumn(bar_width=30),
                                      TaskProgressColumn(), TimeElapsedColumn(), _eta_column(),
                                      TextColumn("{task.fields[info]}"), transient=True, redirect_stdout=True,
                                      redirect_stderr=True)
        _state["progress"].start()
    return _state["progress"]


def _eta_column():
    """A rich column: the caller's ETA counting down, else the elapsed-time extrapolation (module docstring)."""
    from rich.progress import ProgressColumn
    from rich.text import Text

    class EtaColumn(ProgressColumn):
        def render(self, task) -> Text:
            if task.fields.get("eta") is not None:
                left = max(task.fields["eta"] - time.monotonic(), 0.0)
            elif task.completed > 0 and task.elapsed:
                left = task.elapsed * max(task.total - task.completed, 0.0) / task.completed
            else:
                return Text("ETA --:--", style="progress.remaining")
            return Text(f"ETA {format_seconds(left)}", style="progress.remaining")

    return EtaColumn()


def format_seconds(seconds: float) -> str:
    """``h:mm:ss`` (or ``m:ss`` under an hour) of a non-negative duration in seconds."""
    s = int(round(seconds))
    h, rest = divmod(s, 3600)
    return f"{h}:{rest // 60:02d}:{rest % 60:02d}" if h else f"{rest // 60}:{rest % 60:02d}"
