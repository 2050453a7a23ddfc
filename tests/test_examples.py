"""Every script in examples/ runs at a small size and reproduces its headline number against its reference."""

import numpy as np
import pytest


@pytest.fixture(scope="module")
def example(load_script):
    return lambda name: load_script(f"examples/{name}.py")


def test_01_cantilever(example):
    out = example("01_cantilever").main(h=0.25)
    assert out["converged"]
    assert out["w"] == pytest.approx(out["w_ref"], rel=0.005)  # Euler-Bernoulli with L: -0.13 % at 258 vertices


def test_02_plate_from_mesh_file(example, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # the script writes square_plate.vtu into the working directory
    out = example("02_plate_from_mesh_file").main()
    assert out["converged"] and (tmp_path / "square_plate.vtu").exists()
    assert out["w"] == pytest.approx(out["w_ref"], rel=0.02)  # Kirchhoff, a_eff = a - 3 s: +1.03 % at 2,401 vertices


def test_04_tape_spring_fold(example):
    out = example("04_tape_spring_fold").main(h=2.0)
    assert out["completed"]
    M = out["M"]
    assert M.argmax() not in (0, len(M) - 1) and M[-1] < 0.2 * M.max()  # it peaked and snapped
    assert M[-1] == pytest.approx(out["M_star"], rel=0.15)  # Wuest's propagation moment: -7 % at 624 vertices


def test_05_cap_eversion_barrier(example):
    out = example("05_cap_eversion_barrier").main(h=1.4)
    assert out["converged"] and out["index1"]
    assert out["barrier"] == pytest.approx(out["thesis"], rel=0.15)  # +5.4 % at 199 vertices


def test_06_two_state_topology(example):
    pytest.importorskip("nlopt")
    out = example("06_two_state_topology").main(evaluations=25)
    assert out["feasible"] and out["M"] <= out["bound"] * (1 + 1e-3) and out["volume"] <= 0.7 * (1 + 1e-3)
    assert out["C"] < 0.99 * out["C_uniform"]  # -5.8 % against the uniform design at 115 vertices


def test_03_light_driven_disc(example):
    out = example("03_light_driven_disc").main(h=0.12)
    assert out["resolution"] <= 0.0025
    assert out["critical"] == pytest.approx(out["reference"], rel=0.08)  # free-plate FvK Ritz model
    assert min(out["aspect_before"]) > 0.6 and out["aspect_after"] < out["aspect_before"][-1]  # bowl, then less so


def test_07_custom_material(example):
    out = example("07_custom_material").main(h=0.5, stretches=(1.5, 2.5))
    # homogeneous uniaxial tension is exact on linear triangles: the closed form to solver tolerance
    np.testing.assert_allclose(out["P"], out["P_ref"], rtol=1e-6)


def test_09_plate_modes(example):
    out = example("09_plate_modes").main(h=0.1)
    clamped, square = out["clamped circular"], out["simply supported square"]
    assert clamped["certified"] and square["certified"]
    # dynamics suite study at 420 / 142 vertices: -0.04 ... +1.71 % (radius: the band's measured clamp line; the
    # mid-band radius gave +6.7 ... +8.6 %) and 0.2 ... 1.9 %
    assert np.all(np.abs(clamped["lam"] / clamped["reference"] - 1) < 0.025)
    assert np.all(np.abs(square["lam"] / square["reference"] - 1) < 0.025)


@pytest.mark.slow  # four dynamic runs of ~50 steps on 199 vertices, plus the ParaView series (about 1 min)
def test_08_cap_snap_dynamics(example, tmp_path):
    out = example("08_cap_snap_dynamics").main(h=1.4, low=0.01, high=0.02, steps=1, out=str(tmp_path))
    assert out["everted"] and out["low"] == 0.015 and out["high"] == 0.02  # measured: 0.015 does not evert, 0.02 does
    assert out["work"] >= out["barrier"]  # the NEB barrier is a lower bound of the work an everting pulse does
    assert out["pvd"].exists() and len(list((tmp_path / "cap_snap").glob("*.vtu"))) > 10
