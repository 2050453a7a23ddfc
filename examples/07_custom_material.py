"""Your own material: a Mooney-Rivlin sheet written as a sympy expression, stretched uniaxially.

Problem: a flat strip (L = 4, b = 1, t = 0.05, mm) of an incompressible
Mooney-Rivlin elastomer (c10 = 0.3, c01 = 0.1 MPa) is pulled to stretch
lambda along x, free to narrow (plane stress, incompressible: thickness
stretch 1/(lambda lambda_2)).  The membrane density is written in the
invariants of C = A^-1 a; the library differentiates it, generates numba
code and caches it (about a minute to compile the first time, instant after).

Reference: homogeneous uniaxial tension, nominal stress (force per reference
cross-section b t)  P = 2 (lambda - lambda^-2) (c10 + c01 / lambda).  The
deformation is homogeneous, which linear triangles represent exactly, so the
discrete reaction matches it to solver tolerance (relative error 3e-13 at h = 0.5).
"""

import numpy as np
import sympy

import ddg_shell as ds


def main(h=0.5, stretches=(1.25, 1.5, 2.0, 2.5)):
    # ---- the new density, in <= 10 lines
    v = ds.shell.invariants()                       # trC, detC, trK, trK2, ... and E, nu, mu, lam
    c10, c01 = sympy.symbols("c10 c01")
    I1 = v.trC + 1 / v.detC                         # 3D invariants with lambda_3^2 = 1 / det C
    I2 = v.detC + v.trC / v.detC
    W_s = c10 * (I1 - 3) + c01 * (I2 - 3)           # per unit reference area and thickness
    W_b = 2 * (c10 + c01) * (v.trK**2 + v.trK2)     # quadratic bending at nu = 1/2
    law = ds.shell.density_from_expression(W_s, W_b, name="my_mooney_rivlin", c10=0.3, c01=0.1)
    # ---- the strip
    L, b, t = 4.0, 1.0, 0.05
    mesh = ds.mesh.strip(L=L, b=b, h=h)
    shell = ds.ShellEnergy(mesh, ds.Material(E=1.2, nu=0.3, thickness=t), law=law)  # E, nu unused by this law
    X = mesh.X
    left, right = np.isclose(X[:, 0], 0.0), np.isclose(X[:, 0], L)
    corner = np.nonzero(left & np.isclose(X[:, 1], X[left, 1].min()))[0]
    x, P, P_ref = None, [], []
    for lam in stretches:
        bcs = [ds.Clamp(mesh, left, components=(0,)), ds.Clamp(mesh, corner, components=(1,)),
               ds.Clamp(mesh, np.ones(mesh.n_vertices, bool), components=(2,)),  # it stays flat
               ds.Clamp(mesh, right, components=(0,), displacement=((lam - 1) * L, 0, 0))]
        result = ds.solve(shell, bcs, x_init=x)
        assert result.converged, result
        x = result.x
        force = shell.gradient(x)[right, 0].sum()   # internal force on the pulled end
        P.append(force / (b * t))
        P_ref.append(2 * (lam - lam**-2) * (0.3 + 0.1 / lam))
    P, P_ref = np.array(P), np.array(P_ref)
    for lam, p, p_ref in zip(stretches, P, P_ref):
        print(f"lambda {lam:4.2f}: P = {p:.6f} MPa, closed form {p_ref:.6f} (rel. error {p / p_ref - 1:+.1e})")
    return {"stretch": np.array(stretches), "P": P, "P_ref": P_ref}


if __name__ == "__main__":
    main()
