"""Figures of tape-spring designs (matplotlib, Agg backend, imported inside each function).

* ``density_top``: the density over the flat chart (x along the tape, s the arc length across it),
  optional dotted lines at given s (e.g. the neutral-axis crossings), named in a legend.
* ``folded_side``: side view (x-z) of a folded state, faces painted far-to-near in y, shaded by density.
* ``headline_plot``: spec Fig. 5.1: the top views of a pair of designs above their folded side views,
  with one density colour bar.

Lengths in mm (the thesis units); density rho in [0, 1] on the ``gray_r`` scale (black = solid).
"""

from __future__ import annotations

import numpy as np

from ..post.plots import pyplot, write_figure

DENSITY_LABEL = "density rho (0 void, 1 solid)"


def _label_equal_axes(ax, xlabel: str, ylabel: str, title: str) -> None:
    """Equal aspect, axis labels (with units) and a title in the small fonts of the Fig. 5.1 panels."""
    ax.set_aspect("equal")
    ax.set_xlabel(xlabel, fontsize=7)
    ax.set_ylabel(ylabel, fontsize=7)
    ax.set_title(title, fontsize=8)
    ax.tick_params(labelsize=6)


def density_top(ax, mesh, rho: np.ndarray, title: str = "", lines: dict | None = None):
    """Draw the per-face density ``rho`` (F,) over ``mesh.chart`` (N, 2) [mm]; returns the mappable.

    ``lines``: legend label -> arc lengths s [mm] drawn as dotted horizontal lines.
    """
    art = ax.tripcolor(mesh.chart[:, 0], mesh.chart[:, 1], mesh.faces, facecolors=np.asarray(rho, float),
                       cmap="gray_r", vmin=0.0, vmax=1.0)
    for label, values in (lines or {}).items():
        for k, s in enumerate(np.atleast_1d(values)):
            ax.axhline(s, color="tab:red", lw=0.6, ls=":", label=label if k == 0 else None)
    if lines:
        ax.legend(fontsize=6, loc="upper right")
    _label_equal_axes(ax, "x along the tape [mm]", "s across [mm]", title)
    return art


def folded_side(ax, x: np.ndarray, faces: np.ndarray, rho: np.ndarray, title: str = ""):
    """Side view (x-z) of positions ``x`` (N, 3) [mm], faces ``faces`` (F, 3) shaded by ``rho`` (F,)."""
    from matplotlib.collections import PolyCollection

    order = np.argsort(x[faces].mean(axis=1)[:, 1])
    polys = x[faces[order]][:, :, [0, 2]]
    art = PolyCollection(polys, array=np.asarray(rho, float)[order], cmap="gray_r", clim=(0.0, 1.0),
                         edgecolors="face", linewidths=0.1)
    ax.add_collection(art)
    ax.autoscale()
    _label_equal_axes(ax, "x [mm]", "z [mm]", title)
    return art


def headline_plot(path, panels: list[dict]) -> None:
    """Top views (upper rows) and folded side views (lower row) of one or two designs, one colour bar.

    Each panel: ``mesh`` (ShellMesh with a chart), ``rho`` (F,), ``x_folded`` (N, 3), ``title`` (top view),
    ``folded_title``, optional ``lines`` (as ``density_top``).
    """
    plt = pyplot()
    fig = plt.figure(figsize=(12, 7.5))
    n = len(panels)
    art = None
    for i, p in enumerate(panels):
        ax = fig.add_axes([0.06, 0.84 - 0.2 * i, 0.82, 0.11])
        art = density_top(ax, p["mesh"], p["rho"], p["title"], p.get("lines"))
    for i, p in enumerate(panels):
        ax = fig.add_axes([0.07 + 0.84 / n * i, 0.06, 0.84 / n - 0.07, 0.5])
        folded_side(ax, p["x_folded"], p["mesh"].faces, p["rho"], p.get("folded_title", ""))
    fig.colorbar(art, cax=fig.add_axes([0.92, 0.25, 0.012, 0.5]), label=DENSITY_LABEL)
    write_figure(fig, path, dpi=130)
