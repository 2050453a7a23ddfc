"""Progress bars: silent off a terminal or when quiet, drawn on one; the ETA rules; the validate estimate."""

import io
import time

import pytest

from ddg_shell import progress
from ddg_shell.cli import remaining_estimate


class FakeTerminal(io.StringIO):
    def isatty(self):
        return True


@pytest.fixture
def terminal(monkeypatch):
    """A function that makes stdout a (fake) terminal and returns it (called in the test: pytest's capture
    puts its own stdout back between a fixture's setup and the test)."""
    monkeypatch.delenv("DDG_SHELL_QUIET", raising=False)

    def attach():
        out = FakeTerminal()
        monkeypatch.setattr("sys.stdout", out)
        return out

    return attach


def test_silent_off_a_terminal(capsys):
    assert not progress.enabled()  # pytest captures stdout: not a terminal
    with progress.bar("work", 10) as b:
        b.update(5, info="half")
    assert capsys.readouterr().out == ""


def test_drawn_on_a_terminal_and_quiet(terminal, monkeypatch):
    screen = terminal()
    assert progress.enabled()
    with progress.bar("outer work", 4) as outer:
        with progress.bar("inner work", 2) as inner:  # nested: one display, two rows
            inner.update(1, info="inner half")
            outer.update(2, info="outer half")
            time.sleep(0.3)  # rich refreshes 10 times a second
    text = screen.getvalue()
    assert "outer work" in text and "inner work" in text and "inner half" in text and "ETA" in text
    assert progress._state["progress"] is None  # the display stops with its last bar
    for off in (lambda: progress.set_quiet(True), lambda: monkeypatch.setenv("DDG_SHELL_QUIET", "1")):
        off()
        assert not progress.enabled() and isinstance(progress.bar("x", 1), progress._SilentBar)
        progress.set_quiet(False)
    assert not isinstance(progress.bar(None, 1), progress.Bar)  # no label: no bar


def test_cases_yields_every_item(terminal):
    screen = terminal()
    assert list(progress.cases(["a", "b", "c"], "cases")) == ["a", "b", "c"]
    assert "cases" in screen.getvalue()


def test_eta_column():
    """Extrapolation from the elapsed time, or the caller's ETA counting down."""
    column = progress._eta_column()

    class Task:
        completed, total, elapsed, fields = 25.0, 100.0, 10.0, {"eta": None}

    assert str(column.render(Task())) == "ETA 0:30"  # 10 s for a quarter: 30 s for the rest
    Task.fields = {"eta": time.monotonic() + 3725.4}
    assert str(column.render(Task())) == "ETA 1:02:05"
    Task.completed, Task.fields = 0.0, {"eta": None}
    assert str(column.render(Task())) == "ETA --:--"


def test_remaining_estimate():
    """Remaining suites' estimates scaled by measured / estimated of the suites done."""
    assert remaining_estimate([], [], [60, 1110]) == 1170  # nothing measured yet: the estimates
    assert remaining_estimate([60, 1110], [90, 1665], [90, 230]) == pytest.approx(1.5 * 320)
    assert remaining_estimate([60], [30], []) == 0.0
