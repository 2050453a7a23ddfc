"""Dask sweep of topology-optimization cells: a tiny 2-cell sweep on a LocalCluster, resumed per cell."""

import json

import pytest

pytest.importorskip("dask.distributed")
pytest.importorskip("nlopt")

from ddg_shell.errors import CheckpointError, CheckpointMismatch  # noqa: E402
from ddg_shell.topopt.mma import MMASettings  # noqa: E402
from ddg_shell.topopt.sweep import CellSpec, run_sweep  # noqa: E402
from ddg_shell.topopt.tape import TapeGeometry  # noqa: E402


def test_two_cell_sweep_runs_on_dask_and_resumes(tmp_path):
    common = dict(h=4.0, geometry=TapeGeometry(L=60.0, fold_deg=20.0), settings=MMASettings(max_eval=12))
    base = CellSpec(Vf=0.7, d=1.0, **common)
    tight = CellSpec(Vf=0.7, d=1.0, moment_max=500.0, **common)
    loose = CellSpec(Vf=0.7, d=1.0, moment_max=1e4, **common)
    results = run_sweep([base, tight, loose], tmp_path, n_workers=1, progress=None)
    by_key = {r["key"]: r for r in results}
    assert by_key[base.key]["status"] == "ok" and by_key[base.key]["evaluations"] == 12
    assert by_key[loose.key]["status"] == "inactive"  # bound above the unconstrained baseline
    assert by_key[tight.key]["status"] in ("ok", "infeasible")
    assert by_key[tight.key]["evaluations"] > 0
    if by_key[tight.key]["status"] == "ok":
        assert by_key[tight.key]["M"] <= 500.0 * 1.001
    saved = json.loads((tmp_path / base.key / "result.json").read_text())
    assert saved["C"] == by_key[base.key]["C"]
    # a second sweep finds every cell done and returns the stored results without re-running
    (tmp_path / base.key / "record.jsonl").unlink()
    again = run_sweep([base, tight], tmp_path, n_workers=1, progress=None)
    assert [r["C"] for r in again] == [by_key[base.key]["C"], by_key[tight.key]["C"]]


def test_a_finished_cell_is_not_reused_for_another_interpolation(tmp_path, monkeypatch):
    from dataclasses import replace

    from ddg_shell.topopt.sweep import run_cell

    spec = CellSpec(Vf=0.7, d=1.0, h=4.0, geometry=TapeGeometry(L=60.0, fold_deg=20.0),
                    settings=MMASettings(max_eval=3))
    first = run_cell(spec, tmp_path)
    assert first["penal"] == 1.0 and first["rho_min"] == spec.rho_min
    assert run_cell(spec, tmp_path)["C"] == first["C"]  # same settings: the stored result
    with pytest.raises(CheckpointMismatch, match=r"Minf_h4/result\.json: the problem differs .*changed: spec\.penal"):
        run_cell(replace(spec, penal=2.0), tmp_path)
    with pytest.raises(CheckpointMismatch, match=r"changed: spec\.geometry\.E"):  # any field of the spec counts
        run_cell(replace(spec, geometry=replace(spec.geometry, E=2 * spec.geometry.E)), tmp_path)
    (tmp_path / spec.key / "result.json").write_text('{"key": "vf0.70')  # as left by an interrupted writer
    with pytest.raises(CheckpointError, match="result.json: corrupt JSON"):
        run_cell(spec, tmp_path)
    monkeypatch.setenv("DDG_SHELL_RESUME", "discard")
    again = run_cell(replace(spec, penal=2.0), tmp_path)  # recomputed, over the corrupt result
    assert again["penal"] == 2.0 and again["C"] != first["C"]
