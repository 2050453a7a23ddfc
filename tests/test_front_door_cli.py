"""The CLI's promises: --version, one-line input errors with exit status 2, validate's estimates and Dask options."""

import os
import types

import numpy as np
import pytest

import ddg_shell as ds
from ddg_shell import cli, progress
from ddg_shell.post import Check, SuiteResult


def one_line_error(capsys, argv, *needles):
    """``main(argv)`` exits 2 with one line on stderr containing every needle, and no traceback."""
    assert cli.main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("ddg-shell: error: ") and "Traceback" not in err, err
    for needle in needles:
        assert needle in err, err


def test_version(capsys):
    assert cli.main(["--version"]) == 0
    assert capsys.readouterr().out.strip() == f"ddg-shell {ds.__version__}"


@pytest.mark.parametrize("argv", [["--quiet", "view", "missing.vtu"], ["view", "missing.vtu"]])
def test_quiet_switches_the_bars_off(argv, capsys):
    try:
        assert cli.main(argv) == 2  # the missing file; the options are applied before the command runs
        assert progress._state["quiet"] is ("--quiet" in argv)
    finally:
        progress.set_quiet(False)


@pytest.mark.parametrize("argv, needles", [
    (["view", "no/such/file.vtu"], ["no/such/file.vtu", "no such file"]),
    (["validate", "ch9"], ["invalid choice: 'ch9'"]),
    (["validate", "--level", "medium"], ["invalid choice: 'medium'"]),
    (["validate", "ch5", "--workers", "0"], ["--workers", "at least 1"]),
    (["validate", "ch5", "--workers", "two"], ["--workers", "not a whole number"]),
    (["validate", "ch5", "--scheduler", "localhost"], ["--scheduler", "HOST:PORT"]),
    (["validate", "ch2", "--workers", "2"], ["Dask-backed suites (ch5)", "not to ch2"]),
    (["demo", "--h", "0"], ["--h", "(0, 1]"]),
    (["demo", "--h", "abc"], ["not a number"]),
    (["demo", "--vtu", "/no/such/folder/d.vtu"], ["--vtu", "not a file in an existing folder"]),
    (["frobnicate"], ["invalid choice: 'frobnicate'"]),
])
def test_input_errors_are_one_line(capsys, argv, needles):
    one_line_error(capsys, argv, *needles)


def test_bad_field_and_bad_file(capsys, tmp_path):
    mesh = ds.mesh.strip(L=2.0, b=1.0, h=0.5)
    ds.mesh.write_vtu(tmp_path / "s.vtu", mesh)
    one_line_error(capsys, ["view", str(tmp_path / "s.vtu"), "--field", "nope", "--png", str(tmp_path / "o.png")],
                   "no field 'nope'")
    (tmp_path / "garbage.vtu").write_text("not a vtu file")
    one_line_error(capsys, ["view", str(tmp_path / "garbage.vtu")], "garbage.vtu")
    (tmp_path / "file").write_text("")
    one_line_error(capsys, ["validate", "ch2", "--out", str(tmp_path / "file")], "not a folder")


def test_validate_estimates_and_dask_options(capsys, monkeypatch, tmp_path):
    """Per-suite estimates up front; before the second suite the remaining estimate scaled by the first's
    measured / estimated ratio; --workers / --scheduler reach the suite through its environment, then vanish."""
    seen = {}

    def fake_suite(name, pause):
        def run(level, out_dir):
            seen[name] = (os.environ.get("DDG_SHELL_DASK_WORKERS"), os.environ.get("DDG_SHELL_DASK_SCHEDULER"),
                          progress._state["quiet"])
            (out_dir / name).mkdir(parents=True, exist_ok=True)
            return SuiteResult(name, [Check("c", "ok", "ok", True)], pause, out_dir / name / "report.md")
        return types.SimpleNamespace(run=run)

    monkeypatch.setattr(cli, "SUITES", {"a": cli.Suite("a", 60, 1000), "b": cli.Suite("b", 300, 3000, dask=True)})
    monkeypatch.setattr(cli, "_load_suite", lambda name: fake_suite(name, 0.0))
    monkeypatch.delenv("DDG_SHELL_DASK_WORKERS", raising=False)
    monkeypatch.delenv("DDG_SHELL_DASK_SCHEDULER", raising=False)
    clock = iter(np.arange(0.0, 1e4, 50.0))  # every perf_counter call advances 50 s: suite a takes 50 s
    monkeypatch.setattr(cli, "time", types.SimpleNamespace(perf_counter=lambda: float(next(clock))))
    assert cli.main(["validate", "--quiet", "--out", str(tmp_path), "--workers", "3",
                     "--scheduler", "tcp://127.0.0.1:8786"]) == 0
    out = capsys.readouterr().out
    assert "roughly 6 min on 2 cores (a ~60 s, b ~5 min)" in out
    assert "[1/2] a (level quick, estimated ~60 s)" in out
    assert "== a: PASS in 50.0 s (estimated 60 s)" in out
    assert "[2/2] b (level quick, estimated ~5 min; all remaining ~4 min)" in out  # 300 s x 50/60 = 250 s
    progress.set_quiet(False)
    assert seen == {"a": ("3", "tcp://127.0.0.1:8786", True), "b": ("3", "tcp://127.0.0.1:8786", True)}
    assert "DDG_SHELL_DASK_WORKERS" not in os.environ and "DDG_SHELL_DASK_SCHEDULER" not in os.environ
    assert (tmp_path / "index.md").is_file()


def test_demo_writes_its_vtu(capsys, tmp_path):
    """The demo's VTU holds the state it reports: the mean tip deflection printed as w_num."""
    import meshio

    path = tmp_path / "demo.vtu"
    assert cli.main(["demo", "--vtu", str(path)]) == 0
    out = capsys.readouterr().out
    assert f"deformed state: {path}" in out
    w_printed = float(out.split("w_num = ")[1].split()[0])
    m = meshio.read(path)
    X = m.points - m.point_data["displacement"]
    tip = np.isclose(X[:, 0], 10.0)
    assert -m.point_data["displacement"][tip, 2].mean() == pytest.approx(w_printed, rel=1e-6)
