"""PNG figures of bands and saddles (matplotlib, Agg backend, imported inside each function).

* ``surface_grid``: top and side views of shell configurations, faces coloured
  by the height z (or another vertex field), one column per configuration.
* ``band_energy_plot``: energy along relaxed bands against normalized arc length.
* ``profile_plot``: cross-section curves (x, z).
* ``residual_plot``: NEB residual ``max |sigma|`` against iteration.
* ``sweep_plot``: a measured series against published points (optionally log-log).

Lengths in mm and energies in mJ in the labels (the thesis units).
"""

from __future__ import annotations

import numpy as np

from ..post.plots import pyplot, save_figure, write_figure


def surface_grid(path, panels: list[dict], *, title: str = "", color_label: str = "z [mm]") -> None:
    """Top (upper row) and side (lower row, looking along +y) views of each panel.

    Each panel is a dict with ``mesh`` (ShellMesh), ``x`` (N, 3) positions,
    ``title`` and optionally ``values`` (N,) (default: the height z); faces are
    coloured by the mean of their vertices' values, on one symmetric colour
    scale for all panels.
    """
    plt = pyplot()
    from matplotlib import cm, colors

    face_values = [np.asarray(p.get("values", p["x"][:, 2]), float)[p["mesh"].faces].mean(axis=1) for p in panels]
    vmax = max(float(np.abs(v).max()) for v in face_values) or 1.0
    norm = colors.Normalize(-vmax, vmax)
    n = len(panels)
    fig = plt.figure(figsize=(3.0 * n + 1.0, 5.0))
    for j, (panel, values) in enumerate(zip(panels, face_values)):
        x, faces = panel["x"], panel["mesh"].faces
        for row, (elev, azim) in enumerate(((90.0, -90.0), (0.0, -90.0))):
            ax = fig.add_axes([j / (n + 0.35), 0.45 - 0.45 * row, 1.0 / (n + 0.35), 0.45 if row == 0 else 0.5],
                              projection="3d")
            surf = ax.plot_trisurf(x[:, 0], x[:, 1], x[:, 2], triangles=faces, linewidth=0.0, antialiased=False)
            surf.set_facecolor(cm.coolwarm(norm(values)))
            ax.view_init(elev, azim)
            ax.set_box_aspect(np.maximum(np.ptp(x, axis=0), 1e-3), zoom=1.25 if row == 0 else 1.6)
            ax.set_axis_off()
            if row == 0:
                ax.set_title(panel["title"], fontsize=9)
    cax = fig.add_axes([1.0 - 0.28 / (n + 0.35), 0.2, 0.02, 0.6])
    fig.colorbar(cm.ScalarMappable(norm=norm, cmap="coolwarm"), cax=cax, label=color_label)
    if title:
        fig.suptitle(title, fontsize=10)
    write_figure(fig, path, dpi=110)


def band_energy_plot(path, series: list[dict], *, title: str = "") -> None:
    """Energy [mJ] against normalized arc length.

    Series dicts: ``label``, ``s`` (K+1,) arc length, ``energy`` (K+1,), optional matplotlib ``style``.
    """
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6.0, 4.0))
    for item in series:
        s, e = np.asarray(item["s"], float), np.asarray(item["energy"], float)
        line, = ax.plot(s / s[-1], e, item.get("style", "o-"), mfc="none", label=item["label"])
        top = int(np.argmax(e))
        ax.plot(s[top] / s[-1], e[top], "*", ms=14, color=line.get_color())
    ax.set(xlabel="normalized arc length along the band", ylabel="energy [mJ]", title=title)
    save_figure(fig, ax, path, legend_fontsize=8)


def profile_plot(path, curves: list[dict], *, title: str = "", xlabel: str = "x [mm]",
                 ylabel: str = "z [mm]") -> None:
    """Cross-section curves; dicts with ``label``, ``x``, ``z`` (and optional matplotlib ``style``)."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(7.0, 3.6))
    for c in curves:
        ax.plot(c["x"], c["z"], c.get("style", "-"), label=c["label"])
    ax.set(xlabel=xlabel, ylabel=ylabel, title=title)
    ax.set_aspect("equal")
    save_figure(fig, ax, path, legend_fontsize=8)


def residual_plot(path, series: list[dict], *, title: str = "") -> None:
    """``max |sigma|`` [N] against iteration (log scale); dicts with ``label``, ``iteration``, ``max_force``."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6.0, 4.0))
    for item in series:
        ax.semilogy(item["iteration"], item["max_force"], "-", label=item["label"])
    ax.set(xlabel="iteration", ylabel="max_k |sigma_k| [N]", title=title)
    save_figure(fig, ax, path)


def sweep_plot(path, series: list[dict], *, xlabel: str, ylabel: str, title: str = "", loglog: bool = False,
               slopes: tuple = ()) -> None:
    """Series (dicts ``label``, ``x``, ``y``, optional ``style`` "reference" for open markers) and guide slopes."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6.0, 4.2))
    for item in series:
        x, y = np.asarray(item["x"], float), np.asarray(item["y"], float)
        ax.plot(x, y, "s" if item.get("style") == "reference" else "o-",
                mfc="none" if item.get("style") == "reference" else None, label=item["label"])
    if loglog:
        ax.set_xscale("log")
        ax.set_yscale("log")
        x0, y0 = float(np.asarray(series[0]["x"], float)[0]), float(np.asarray(series[0]["y"], float)[0])
        xs = np.array([x0, max(float(np.max(s["x"])) for s in series)])
        for p, style in zip(slopes, (":", "--", "-.", (0, (1, 3)))):
            ax.plot(xs, y0 * (xs / x0) ** p, color="k", ls=style, lw=1, label=f"slope {p:g}")
    ax.set(xlabel=xlabel, ylabel=ylabel, title=title)
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    fig.tight_layout()
    write_figure(fig, path, dpi=130)
