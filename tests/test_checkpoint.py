"""Checkpointed continuation: a run killed mid-way and resumed reproduces the uninterrupted curve."""

import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest

from ddg_shell.checkpoint import atomic_write_text, load_checkpoint

SCRIPT = textwrap.dedent('''
    import sys, json, time
    import numpy as np
    import ddg_shell as ds
    mesh = ds.mesh.strip(2.0, 0.4, h=0.1)
    left = ds.band_nodes(mesh, lambda X: np.isclose(X[:, 0], 0.0))
    right = ds.band_nodes(mesh, lambda X: np.isclose(X[:, 0], 2.0))
    shell = ds.ShellEnergy(mesh, ds.Material(1.0e4, 0.3, 0.01))
    rot = ds.PrescribedRotation(mesh, right, axis=(0, 1, 0), center=(2.0, 0, 0), slide=(1, 0, 0))
    delay = float(sys.argv[3])

    def set_angle(v):
        rot.angle = np.radians(v)

    def record(x, res, v):
        time.sleep(delay)
        return {"M": res.reaction_moment(right, (2.0, 0, 0))[1], "E": res.energy}

    run = ds.continuation(set_angle, shell, [ds.Clamp(mesh, left), rot], 0.0, 60.0, step=5.0,
                          record=record, checkpoint=sys.argv[1], solve_options={"linear_solver": "superlu"})
    json.dump({"values": run.values.tolist(), "M": run.series("M").tolist(), "E": run.series("E").tolist()},
              open(sys.argv[2], "w"))
''')


def _run(script, ckpt, out, delay, wait=True):
    cmd = [sys.executable, str(script), str(ckpt), str(out), str(delay)]
    return subprocess.run(cmd, check=True) if wait else subprocess.Popen(cmd)


def test_killed_and_resumed_run_matches_uninterrupted(tmp_path):
    import json

    script = tmp_path / "run.py"
    script.write_text(SCRIPT)
    _run(script, tmp_path / "a.npz", tmp_path / "a.json", 0.0)
    reference = json.loads((tmp_path / "a.json").read_text())
    assert len(reference["values"]) == 12

    ckpt = tmp_path / "b.npz"
    proc = _run(script, ckpt, tmp_path / "b.json", 0.3, wait=False)
    deadline = time.time() + 120
    while time.time() < deadline:
        if ckpt.exists() and len(load_checkpoint(ckpt)[1]["values"]) >= 3:
            break
        time.sleep(0.05)
    proc.kill()
    proc.wait()
    steps_before = len(load_checkpoint(ckpt)[1]["values"])
    assert 3 <= steps_before < 12, "the run must be killed mid-way"
    _run(script, ckpt, tmp_path / "b.json", 0.0)
    resumed = json.loads((tmp_path / "b.json").read_text())
    assert resumed["values"] == reference["values"]
    np.testing.assert_array_equal(resumed["M"], reference["M"])
    np.testing.assert_array_equal(resumed["E"], reference["E"])


def test_atomic_write_keeps_old_file_on_failure(tmp_path, monkeypatch):
    target = tmp_path / "report.md"
    atomic_write_text(target, "old")

    def boom(*args):
        raise OSError("disk full")

    monkeypatch.setattr("os.replace", boom)
    with pytest.raises(OSError):
        atomic_write_text(target, "new")
    assert target.read_text() == "old"
    assert list(tmp_path.iterdir()) == [target]
