"""Face loop of the discrete shell energy, gradient and exact Hessian (numba).

One code path serves energy (mode 0), energy + gradient (mode 1) and
energy + gradient + Hessian (mode 2).  Per face (q0, q1, q2) with the
opposite vertices (p0, p1, p2) across its edges (edge i is opposite q_i):

* stretching: metric ``a = [e_a . e_b]`` with ``e1 = q1 - q0``, ``e2 = q2 - q0``;
* bending: the face normal ``n`` and the normal ``n_i`` of the neighbour
  across edge ``i`` (its own orientation ``(q_k, q_j, p_i)``, ``j = i+1``,
  ``k = i+2``), the mid-edge normal ``m_i = (n + n_i) / |n + n_i|`` (unit
  bisector of the unit normals; ``m_i = n`` on a boundary edge) and

      s_i = (q_i - q_j) . m_i ,

  the height of q_i above edge i measured along ``m_i``.  Because every
  ``m_i`` is perpendicular to its edge, spec eq. A.4
  ``b = 2 [[e1.(m1 - m0), e1.(m2 - m0)], [e2.(m1 - m0), e2.(m2 - m0)]]``
  equals exactly ``b = 2 [[s0 + s1, s0], [s0, s0 + s2]]``, which is
  symmetric by construction.  On a boundary edge ``s_i = 0`` identically
  (``q_i - q_j`` lies in the face plane), so the edge carries no bending.

Derivatives follow the chain ``positions -> N, N_i -> n, n_i -> m_i -> s_i
-> b -> W_b`` with the normalization rule for ``u = v / |v|``::

    du = P dv / |v|,    P = I - u u^T
    z . d2u = -(1/|v|) [(G_u^T z)(grad|v|)^T + (grad|v|)(G_u^T z)^T] - (z.u) G_u^T G_u + (P z/|v|) . d2v

where ``G_u = P grad(v) / |v|``; the last term needs the second derivative of
the inner vector only contracted with a vector.  For a triangle normal
``N = (b - a) x (c - a)`` the Jacobian block of vertex v is the skew matrix
``[prev(v) - next(v)]_x`` and ``z . d2N`` has blocks ``sigma_uv C`` with
``C = -[z]_x`` and ``sigma = [[0, 1, -1], [-1, 0, 1], [1, -1, 0]]``.

The local 18 x 18 Hessian (vertex slots q0, q1, q2, p0, p1, p2) is scattered
straight into the CSR data array through ``block_pos`` (see ``sparsity.py``).
"""

from __future__ import annotations

import numba
import numpy as np

from .materials import bending_density, stretching_density

_SIGMA = np.array([[0.0, 1.0, -1.0], [-1.0, 0.0, 1.0], [1.0, -1.0, 0.0]])
# d(b11, b12, b22) / d(s0, s1, s2)
_JBS = np.array([[2.0, 2.0, 0.0], [2.0, 0.0, 0.0], [2.0, 0.0, 2.0]])


@numba.njit(cache=True)
def _triangle_normal(xa, xb, xc, u, dv, G, Jtu, with_jacobian):
    """Unit normal ``u`` of triangle (a, b, c); returns |N| (0 if degenerate).

    Also fills, for each vertex v of (a, b, c), ``dv[v] = prev(v) - next(v)``
    (so that ``d(z . N)/dv = z x dv[v]``) and, if ``with_jacobian``,
    ``G[v] = P [dv]_x / |N|`` (Jacobian of u) and ``Jtu[v] = u x dv`` (gradient of |N|).
    """
    e10, e11, e12 = xb[0] - xa[0], xb[1] - xa[1], xb[2] - xa[2]
    e20, e21, e22 = xc[0] - xa[0], xc[1] - xa[1], xc[2] - xa[2]
    u[0] = e11 * e22 - e12 * e21
    u[1] = e12 * e20 - e10 * e22
    u[2] = e10 * e21 - e11 * e20
    ell = np.sqrt(u[0] * u[0] + u[1] * u[1] + u[2] * u[2])
    if ell == 0.0:
        return 0.0
    for c in range(3):
        u[c] /= ell
        dv[0, c] = xc[c] - xb[c]
        dv[1, c] = xa[c] - xc[c]
        dv[2, c] = xb[c] - xa[c]
    if not with_jacobian:
        return ell
    for v in range(3):
        d = dv[v]
        # skew[d] = [[0, -d2, d1], [d2, 0, -d0], [-d1, d0, 0]]
        S00, S01, S02 = 0.0, -d[2], d[1]
        S10, S11, S12 = d[2], 0.0, -d[0]
        S20, S21, S22 = -d[1], d[0], 0.0
        # P S = S - u (u^T S)
        uS0 = u[0] * S00 + u[1] * S10 + u[2] * S20
        uS1 = u[0] * S01 + u[1] * S11 + u[2] * S21
        uS2 = u[0] * S02 + u[1] * S12 + u[2] * S22
        G[v, 0, 0] = (S00 - u[0] * uS0) / ell
        G[v, 0, 1] = (S01 - u[0] * uS1) / ell
        G[v, 0, 2] = (S02 - u[0] * uS2) / ell
        G[v, 1, 0] = (S10 - u[1] * uS0) / ell
        G[v, 1, 1] = (S11 - u[1] * uS1) / ell
        G[v, 1, 2] = (S12 - u[1] * uS2) / ell
        G[v, 2, 0] = (S20 - u[2] * uS0) / ell
        G[v, 2, 1] = (S21 - u[2] * uS1) / ell
        G[v, 2, 2] = (S22 - u[2] * uS2) / ell
        Jtu[v, 0] = u[1] * d[2] - u[2] * d[1]
        Jtu[v, 1] = u[2] * d[0] - u[0] * d[2]
        Jtu[v, 2] = u[0] * d[1] - u[1] * d[0]
    return ell


@numba.njit(cache=True)
def _unit_normals(x, faces, nrm, nlen):
    """Fill the unit normals ``nrm`` (F, 3) and normal lengths ``nlen`` (F,) = 2 x area; False if one is degenerate."""
    for f in range(faces.shape[0]):
        a, b, c = faces[f, 0], faces[f, 1], faces[f, 2]
        e10, e11, e12 = x[b, 0] - x[a, 0], x[b, 1] - x[a, 1], x[b, 2] - x[a, 2]
        e20, e21, e22 = x[c, 0] - x[a, 0], x[c, 1] - x[a, 1], x[c, 2] - x[a, 2]
        N0 = e11 * e22 - e12 * e21
        N1 = e12 * e20 - e10 * e22
        N2 = e10 * e21 - e11 * e20
        ell = np.sqrt(N0 * N0 + N1 * N1 + N2 * N2)
        if ell == 0.0:
            return False
        nlen[f] = ell
        nrm[f, 0], nrm[f, 1], nrm[f, 2] = N0 / ell, N1 / ell, N2 / ell
    return True


@numba.njit(cache=True, inline="always")
def _vertex_differences(xa, xb, xc, dv):
    """``dv[v] = prev(v) - next(v)`` for the vertices (a, b, c) of a triangle (see ``_triangle_normal``)."""
    for c in range(3):
        dv[0, c] = xc[c] - xb[c]
        dv[1, c] = xa[c] - xc[c]
        dv[2, c] = xb[c] - xa[c]


@numba.njit(cache=True, inline="always")
def _add_normal_gradient(g, slots, z, u, ell, dv):
    """Add ``z . grad(u)`` (u the unit normal of a triangle in local ``slots``) to g (18,)."""
    zu = z[0] * u[0] + z[1] * u[1] + z[2] * u[2]
    y0 = (z[0] - zu * u[0]) / ell
    y1 = (z[1] - zu * u[1]) / ell
    y2 = (z[2] - zu * u[2]) / ell
    for v in range(3):
        o = 3 * slots[v]
        d = dv[v]
        g[o] += y1 * d[2] - y2 * d[1]
        g[o + 1] += y2 * d[0] - y0 * d[2]
        g[o + 2] += y0 * d[1] - y1 * d[0]


@numba.njit(cache=True)
def _add_normal_hessian(H, slots, z, u, ell, G, Jtu, sigma, Gz, C):
    """Add ``z . d2u`` (u the unit normal of a triangle whose vertices sit in local ``slots``) to H.

    ``Gz`` and ``C`` are (3, 3) scratch arrays.
    """
    for v in range(3):
        for c in range(3):
            Gz[v, c] = G[v, 0, c] * z[0] + G[v, 1, c] * z[1] + G[v, 2, c] * z[2]
    zu = z[0] * u[0] + z[1] * u[1] + z[2] * u[2]
    # chain vector y = P z / ell and C = -[y]_x
    y0 = (z[0] - zu * u[0]) / ell
    y1 = (z[1] - zu * u[1]) / ell
    y2 = (z[2] - zu * u[2]) / ell
    C[0, 0], C[0, 1], C[0, 2] = 0.0, y2, -y1
    C[1, 0], C[1, 1], C[1, 2] = -y2, 0.0, y0
    C[2, 0], C[2, 1], C[2, 2] = y1, -y0, 0.0
    for v in range(3):
        rv = 3 * slots[v]
        for w in range(3):
            rw = 3 * slots[w]
            sg = sigma[v, w]
            for c in range(3):
                for cc in range(3):
                    GtG = G[v, 0, c] * G[w, 0, cc] + G[v, 1, c] * G[w, 1, cc] + G[v, 2, c] * G[w, 2, cc]
                    H[rv + c, rw + cc] += (
                        -(Gz[v, c] * Jtu[w, cc] + Jtu[v, c] * Gz[w, cc]) / ell - zu * GtG + sg * C[c, cc]
                    )


@numba.njit(cache=True)
def shell_kernel(
    x, faces, opposite, adjacent, ref_edges, ref_metric, ainv, bstar, k_stretch, k_bend, mu, lam, mode,
    grad_out, hess_data, block_pos, row_stride, face_energy, b_out, face_grad,
):
    """Accumulate the shell energy over all faces; returns (stretching, bending) energy.

    Parameters
    ----------
    x : (N, 3) current positions.
    faces, opposite : (F, 3) int vertex indices and opposite vertices (-1 = boundary).
    adjacent : (F, 3) int face across each edge (-1 = boundary); the mesh must be consistently
        oriented, so that neighbour i's own normal is that of the triangle (q_k, q_j, p_i).
    ref_edges : (F, 6) reference edge vectors E1, E2; ref_metric : (F, 3) A = [Ei . Ej].
    ainv : (F, 3) reference metric inverse (p, q, r).
    bstar : (F, 3) spontaneous second fundamental form (b11, b12, b22).
    k_stretch, k_bend : (F,) face weights A_e t rho and A_e t^3/12 rho.
    mu, lam : material constants.  mode : 0 energy, 1 + gradient, 2 + Hessian.
    grad_out : (N, 3) accumulated gradient (mode >= 1).
    hess_data, block_pos (F, 6, 6), row_stride (N,) : CSR data and scatter map (mode 2).
    face_energy : (F, 2) per-face (stretching, bending) energy, filled if it has F rows.
    b_out : (F, 3) discrete second fundamental form, filled if it has F rows.
    face_grad : (F, 18) each face's own gradient contribution on its stencil (q0, q1, q2, p0, p1, p2;
        zero on a missing neighbour), filled if it has F rows (mode >= 1).
    Returns +inf energies when a face is inverted or a mid-edge normal is undefined.

    Every unit face normal is computed once, up front, and the neighbours'
    are read from that table; mode 2 also evaluates each stencil triangle's
    Jacobians, but the normals it uses are the table's, so that all modes
    return bit-identical energies and gradients (the rest state keeps an
    exactly zero gradient whichever mode evaluates it).
    """
    F = faces.shape[0]
    nrm = np.empty((F, 3))
    nlen = np.empty(F)
    if not _unit_normals(x, faces, nrm, nlen):
        return np.inf, np.inf
    want_face_energy = face_energy.shape[0] == F
    want_b = b_out.shape[0] == F
    want_face_grad = face_grad.shape[0] == F
    sigma = _SIGMA
    e_stretch = 0.0
    e_bend = 0.0
    # scratch
    q = np.empty((6, 3))
    vid = np.empty(6, dtype=np.int64)
    has = np.zeros(3, dtype=np.bool_)
    n = np.empty(3)
    dvn = np.empty((3, 3))
    Gn = np.empty((3, 3, 3))
    Jtun = np.empty((3, 3))
    ni = np.empty((3, 3))
    dvi = np.empty((3, 3, 3))
    Gni = np.empty((3, 3, 3, 3))
    Jtui = np.empty((3, 3, 3))
    elli = np.empty(3)
    s = np.zeros(3)
    m = np.empty((3, 3))
    r_i = np.empty(3)
    w_i = np.empty((3, 3))
    Gm = np.empty((3, 4, 3, 3))
    gd = np.empty((3, 4, 3))
    gr = np.empty((3, 4, 3))
    gs = np.zeros((3, 18))
    G = np.empty((4, 3, 3))
    gW = np.empty(3)
    hW = np.empty((3, 3))
    gB = np.empty(3)
    hB = np.empty((3, 3))
    g_loc = np.empty(18)
    Kg = np.empty(18)
    H = np.empty((18, 18))
    Sv = np.empty(3)
    tri_slots = np.empty(3, dtype=np.int64)
    Wv = np.empty(3)
    face_slots = np.array([0, 1, 2])
    Gz = np.empty((3, 3))
    Cz = np.empty((3, 3))
    e1 = np.empty(3)
    e2 = np.empty(3)
    grad_a = np.zeros((3, 2, 3))  # d a_k / d e_alpha
    Hee = np.empty((2, 3, 2, 3))
    for f in range(F):
        for a in range(3):
            vid[a] = faces[f, a]
            vid[3 + a] = opposite[f, a]
            for c in range(3):
                q[a, c] = x[vid[a], c]
        for a in range(3):
            has[a] = vid[3 + a] >= 0
            if has[a]:
                for c in range(3):
                    q[3 + a, c] = x[vid[3 + a], c]
        p_, q_, r_ = ainv[f, 0], ainv[f, 1], ainv[f, 2]
        # ---------------------------------------------------------- stretching
        for c in range(3):
            e1[c] = q[1, c] - q[0, c]
            e2[c] = q[2, c] - q[0, c]
        # metric change from edge displacements u = e - E: da_ab = u_a.E_b + E_a.u_b + u_a.u_b
        d11 = d12 = d22 = 0.0
        for c in range(3):
            E1c, E2c = ref_edges[f, c], ref_edges[f, 3 + c]
            u1c, u2c = e1[c] - E1c, e2[c] - E2c
            d11 += u1c * (2.0 * E1c + u1c)
            d12 += u1c * E2c + E1c * u2c + u1c * u2c
            d22 += u2c * (2.0 * E2c + u2c)
        Ws = stretching_density(d11, d12, d22, ref_metric[f, 0], ref_metric[f, 1], ref_metric[f, 2],
                                p_, q_, r_, mu, lam, mode, gW, hW)
        if mode >= 2:
            _triangle_normal(q[0], q[1], q[2], n, dvn, Gn, Jtun, True)
        else:
            _vertex_differences(q[0], q[1], q[2], dvn)
        ell = nlen[f]
        for c in range(3):
            n[c] = nrm[f, c]
        if not np.isfinite(Ws) or ell == 0.0:
            return np.inf, np.inf
        ks = k_stretch[f]
        e_stretch += ks * Ws
        # ------------------------------------------------------------- bending
        for i in range(3):
            s[i] = 0.0
            if not has[i]:
                continue
            j = (i + 1) % 3
            k = (i + 2) % 3
            if mode >= 2:
                _triangle_normal(q[k], q[j], q[3 + i], ni[i], dvi[i], Gni[i], Jtui[i], True)
            elif mode == 1:
                _vertex_differences(q[k], q[j], q[3 + i], dvi[i])
            g_f = adjacent[f, i]
            ell_i = nlen[g_f]
            for c in range(3):
                ni[i, c] = nrm[g_f, c]
            if ell_i == 0.0:
                return np.inf, np.inf
            elli[i] = ell_i
            for c in range(3):
                Sv[c] = n[c] + ni[i, c]
            r = np.sqrt(Sv[0] * Sv[0] + Sv[1] * Sv[1] + Sv[2] * Sv[2])
            if r < 1e-12:
                return np.inf, np.inf
            r_i[i] = r
            for c in range(3):
                m[i, c] = Sv[c] / r
            d0 = q[i, 0] - q[j, 0]
            d1 = q[i, 1] - q[j, 1]
            d2 = q[i, 2] - q[j, 2]
            si = d0 * m[i, 0] + d1 * m[i, 1] + d2 * m[i, 2]
            s[i] = si
            if mode == 0:
                continue
            w_i[i, 0] = (d0 - si * m[i, 0]) / r
            w_i[i, 1] = (d1 - si * m[i, 1]) / r
            w_i[i, 2] = (d2 - si * m[i, 2]) / r
            if mode == 1:
                continue
            # G = grad(n + n_i) on the 4 blocks (q0, q1, q2, p_i)
            for v in range(3):
                for c in range(3):
                    for cc in range(3):
                        G[v, c, cc] = Gn[v, c, cc]
                        G[3, c, cc] = 0.0
            for c in range(3):
                for cc in range(3):
                    G[k, c, cc] += Gni[i, 0, c, cc]
                    G[j, c, cc] += Gni[i, 1, c, cc]
                    G[3, c, cc] = Gni[i, 2, c, cc]
            mi = m[i]
            for v in range(4):
                for cc in range(3):
                    g0, g1, g2 = G[v, 0, cc], G[v, 1, cc], G[v, 2, cc]
                    mg = mi[0] * g0 + mi[1] * g1 + mi[2] * g2
                    Gm[i, v, 0, cc] = (g0 - mi[0] * mg) / r
                    Gm[i, v, 1, cc] = (g1 - mi[1] * mg) / r
                    Gm[i, v, 2, cc] = (g2 - mi[2] * mg) / r
                    gr[i, v, cc] = mg
                    gd[i, v, cc] = Gm[i, v, 0, cc] * d0 + Gm[i, v, 1, cc] * d1 + Gm[i, v, 2, cc] * d2
            for t in range(18):
                gs[i, t] = 0.0
            for v in range(4):
                slot = v if v < 3 else 3 + i
                for cc in range(3):
                    gs[i, 3 * slot + cc] = gd[i, v, cc]
            for cc in range(3):
                gs[i, 3 * i + cc] += mi[cc]
                gs[i, 3 * j + cc] -= mi[cc]
        b11 = 2.0 * (s[0] + s[1])
        b12 = 2.0 * s[0]
        b22 = 2.0 * (s[0] + s[2])
        if want_b:
            b_out[f, 0] = b11
            b_out[f, 1] = b12
            b_out[f, 2] = b22
        Wb = bending_density(
            b11 - bstar[f, 0], b12 - bstar[f, 1], b22 - bstar[f, 2], p_, q_, r_, mu, lam, mode, gB, hB
        )
        kb = k_bend[f]
        e_bend += kb * Wb
        if want_face_energy:
            face_energy[f, 0] = ks * Ws
            face_energy[f, 1] = kb * Wb
        if mode == 0:
            continue
        # dE/ds_i = kb * Jbs^T gB with Jbs = d(b11, b12, b22)/d(s0, s1, s2) = [[2,2,0],[2,0,0],[2,0,2]]
        cs0 = kb * 2.0 * (gB[0] + gB[1] + gB[2])
        cs1 = kb * 2.0 * gB[0]
        cs2 = kb * 2.0 * gB[2]
        cs = (cs0, cs1, cs2)
        for t in range(18):
            g_loc[t] = 0.0
        for cc in range(3):
            ge1 = ks * (2.0 * gW[0] * e1[cc] + gW[1] * e2[cc])
            ge2 = ks * (gW[1] * e1[cc] + 2.0 * gW[2] * e2[cc])
            g_loc[3 + cc] += ge1
            g_loc[6 + cc] += ge2
            g_loc[cc] -= ge1 + ge2
        # bending: grad s_i = m_i on q_i, -m_i on q_j, plus w_i . grad(n + n_i) with w_i = P_m d_i / r_i;
        # z . grad(N) has the vertex blocks z x dv[v]
        for c in range(3):
            Wv[c] = 0.0
        for i in range(3):
            if not has[i]:
                continue
            j = (i + 1) % 3
            k = (i + 2) % 3
            ci = cs[i]
            for c in range(3):
                g_loc[3 * i + c] += ci * m[i, c]
                g_loc[3 * j + c] -= ci * m[i, c]
                Sv[c] = ci * w_i[i, c]
                Wv[c] += Sv[c]
            tri_slots[0] = k
            tri_slots[1] = j
            tri_slots[2] = 3 + i
            _add_normal_gradient(g_loc, tri_slots, Sv, ni[i], elli[i], dvi[i])
        _add_normal_gradient(g_loc, face_slots, Wv, n, ell, dvn)
        if want_face_grad:
            for t in range(18):
                face_grad[f, t] = g_loc[t]
        for a in range(6):
            if a < 3 or has[a - 3]:
                for cc in range(3):
                    grad_out[vid[a], cc] += g_loc[3 * a + cc]
        if mode == 1:
            continue
        # -------------------------------------------------------------- Hessian
        for t in range(18):
            for u in range(18):
                H[t, u] = 0.0
        # stretching: e-space Hessian mapped to vertices, e1 = q1 - q0, e2 = q2 - q0
        for cc in range(3):
            grad_a[0, 0, cc] = 2.0 * e1[cc]
            grad_a[1, 0, cc] = e2[cc]
            grad_a[1, 1, cc] = e1[cc]
            grad_a[2, 1, cc] = 2.0 * e2[cc]
        Tm = ((-1.0, -1.0), (1.0, 0.0), (0.0, 1.0))
        for al in range(2):
            for c in range(3):
                for be in range(2):
                    for cc in range(3):
                        acc = 0.0
                        for kk in range(3):
                            for ll in range(3):
                                acc += hW[kk, ll] * grad_a[kk, al, c] * grad_a[ll, be, cc]
                        Hee[al, c, be, cc] = ks * acc
            for cc in range(3):
                Hee[al, cc, al, cc] += ks * 2.0 * gW[2 * al]
        for cc in range(3):
            Hee[0, cc, 1, cc] += ks * gW[1]
            Hee[1, cc, 0, cc] += ks * gW[1]
        for u in range(3):
            for v in range(3):
                for al in range(2):
                    tu = Tm[u][al]
                    if tu == 0.0:
                        continue
                    for be in range(2):
                        tv = Tm[v][be]
                        if tv == 0.0:
                            continue
                        for c in range(3):
                            for cc in range(3):
                                H[3 * u + c, 3 * v + cc] += tu * tv * Hee[al, c, be, cc]
        # bending: Gauss-Newton part sum_i grad s_i (sum_j K_ij grad s_j)^T; grad s_i lives on the
        # blocks q0, q1, q2, p_i only
        for i in range(3):
            if not has[i]:
                continue
            for t in range(18):
                Kg[t] = 0.0
            for j2 in range(3):
                if not has[j2]:
                    continue
                Kij = 0.0
                for kk in range(3):
                    for ll in range(3):
                        Kij += _JBS[kk, i] * hB[kk, ll] * _JBS[ll, j2]
                Kij *= kb
                for t in range(18):
                    Kg[t] += Kij * gs[j2, t]
            for v in range(4):
                row0 = 3 * (v if v < 3 else 3 + i)
                for c in range(3):
                    gt = gs[i, row0 + c]
                    for u in range(18):
                        H[row0 + c, u] += gt * Kg[u]
        # bending: curvature of s_i, sum_i c_i d2 s_i (Wv = sum_i c_i w_i from the gradient)
        for i in range(3):
            if not has[i]:
                continue
            ci = cs[i]
            j = (i + 1) % 3
            k = (i + 2) % 3
            r = r_i[i]
            si = s[i]
            for v in range(4):
                sv = 3 * (v if v < 3 else 3 + i)
                for w in range(v, 4):  # symmetric in (v, c) <-> (w, cc): upper blocks, mirrored
                    sw = 3 * (w if w < 3 else 3 + i)
                    for c in range(3):
                        for cc in range(3):
                            GmG = (
                                Gm[i, v, 0, c] * Gm[i, w, 0, cc]
                                + Gm[i, v, 1, c] * Gm[i, w, 1, cc]
                                + Gm[i, v, 2, c] * Gm[i, w, 2, cc]
                            )
                            val = ci * (-(gd[i, v, c] * gr[i, w, cc] + gr[i, v, c] * gd[i, w, cc]) / r - si * GmG)
                            H[sv + c, sw + cc] += val
                            if w > v:
                                H[sw + cc, sv + c] += val
                # grad(d)^T Gm + Gm^T grad(d): d = q_i - q_j
                for c in range(3):
                    for cc in range(3):
                        val = ci * Gm[i, v, c, cc]
                        H[3 * i + c, sv + cc] += val
                        H[sv + cc, 3 * i + c] += val
                        H[3 * j + c, sv + cc] -= val
                        H[sv + cc, 3 * j + c] -= val
            # w . d2 n_i for the neighbour triangle (q_k, q_j, p_i)
            tri_slots[0] = k
            tri_slots[1] = j
            tri_slots[2] = 3 + i
            for c in range(3):
                Sv[c] = ci * w_i[i, c]
            _add_normal_hessian(H, tri_slots, Sv, ni[i], elli[i], Gni[i], Jtui[i], sigma, Gz, Cz)
        # W . d2 n for the face normal, W = sum_i c_i w_i
        _add_normal_hessian(H, face_slots, Wv, n, ell, Gn, Jtun, sigma, Gz, Cz)
        # scatter into CSR data
        for a in range(6):
            if a >= 3 and not has[a - 3]:
                continue
            stride = row_stride[vid[a]]
            for bb in range(6):
                if bb >= 3 and not has[bb - 3]:
                    continue
                pos = block_pos[f, a, bb]
                for c in range(3):
                    row = pos + c * stride
                    for cc in range(3):
                        hess_data[row + cc] += H[3 * a + c, 3 * bb + cc]
    return e_stretch, e_bend

