"""Local refinement at required points (``refine=(h_point, radius)``) of the rectangle-chart generators."""

import math

import numpy as np
import pytest

from ddg_shell.mesh import cylinder, cylindrical_patch, vertices_near

R, L, H = 1.0, 3.0, 0.3
LOADS = [(0.0, L / 2, R), (0.0, L / 2, -R)]


def _edge_length_near(mesh, point, radius):
    """Mean length of the edges with both ends within ``radius`` of ``point``."""
    e = mesh.edges
    d = np.linalg.norm(mesh.X - np.asarray(point), axis=1)
    near = (d[e[:, 0]] < radius) & (d[e[:, 1]] < radius)
    return float(np.linalg.norm(mesh.X[e[near, 0]] - mesh.X[e[near, 1]], axis=1).mean())


def test_refined_cylinder_is_a_closed_tube_graded_at_both_loads():
    """The seam load (phi = 0) and the phi = pi load are refined alike; the seam still closes (chi = 0)."""
    m = cylinder(R, L, H, refine=(H / 4, 0.8))
    assert m.n_vertices - len(m.edges) + m.n_faces == 0  # open tube: two boundary circles, no seam gap
    assert len(m.boundary_vertices) == len(cylinder(R, L, H).boundary_vertices)  # the end rows stay at h
    loads = vertices_near(m, LOADS, tol=1e-9)
    assert np.allclose(m.X[loads], LOADS, atol=1e-12)
    for p in LOADS:
        assert _edge_length_near(m, p, 0.15) < 0.5 * H  # edges ~h/4 .. h/2 within 0.15 of the load
    far = _edge_length_near(m, (0.0, 0.3, -R), 0.3)  # beyond the radius, well away from both loads
    assert far == pytest.approx(H, rel=0.25)


def test_refined_patch_at_a_corner_point():
    m = cylindrical_patch(R, math.pi / 2, L / 2, H, points=[(-R * math.pi / 4, L / 2)], refine=(H / 4, 0.8))
    corner = (-R * math.sin(math.pi / 4), L / 2, R * math.cos(math.pi / 4))
    assert _edge_length_near(m, corner, 0.15) < 0.5 * H
    assert m.n_vertices > cylindrical_patch(R, math.pi / 2, L / 2, H).n_vertices


@pytest.mark.parametrize("kwargs, message", [
    (dict(structured=True, refine=(0.1, 0.5)), "unstructured"),
    (dict(refine=(0.5, 0.5)), "h_point <= h"),
    (dict(refine=(0.1, -1.0)), "radius must be a positive"),
])
def test_refine_refuses_bad_settings(kwargs, message):
    with pytest.raises(ValueError, match=message):
        cylinder(R, L, H, **kwargs)


def test_refine_without_required_points_is_refused():
    with pytest.raises(ValueError, match="needs required points"):
        cylindrical_patch(R, math.pi / 2, L, H, refine=(0.1, 0.5))
