"""Heat maps of `reproduce viewmap`: one PNG per grid (d x el, az x el), one panel per term, with
the run's evaluation camera path drawn on top. Reads only the viewmap CSV (no torch)."""
from __future__ import annotations

import os
from pathlib import Path

os.environ.setdefault("MPLBACKEND", "Agg")

import matplotlib  # noqa: E402

matplotlib.use("Agg")
import matplotlib.patheffects as pe  # noqa: E402
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from reproduce.figures.common import figure_legend, save, suptitle  # noqa: E402

AXES = {"d_el": ("d", "distance"), "az_el": ("az", "azimuth (deg)")}
POSE_INDEX = {"d": 0, "az": 1, "el": 2}


def _titles(meta: dict) -> dict[str, str]:
    w = meta.get("weights", {})
    amim = "-H(post)" if meta.get("amim_form", "posterior_entropy") == "posterior_entropy" else "H(prior) - H(post)"
    return {
        "amim": f"AMIM = {amim} (nats)",
        "nfp": "NFP = log p(o | s, cond) (nats)",
        "frm": "FRM = predicted reward",
        "r_s": f"r^s = {w.get('amim', 0):g} AMIM + {w.get('nfp', 0):g} NFP + {w.get('frm', 0):g} FRM",
        "mine_nats": "MINE I(image; state) (nats)",
    }


def _to_cells(values, grid: np.ndarray) -> np.ndarray:
    """Grid values -> cell coordinates (the i-th grid value at i), piecewise linear between grid
    values and extrapolated linearly past the ends, so unevenly spaced grids get equal cells."""
    v = np.asarray(values, dtype=float)
    if len(grid) == 1:
        return np.zeros_like(v)
    idx = np.arange(len(grid), dtype=float)
    out = np.interp(v, grid, idx)
    lo, hi = v < grid[0], v > grid[-1]
    out[lo] = (v[lo] - grid[0]) / (grid[1] - grid[0])
    out[hi] = len(grid) - 1 + (v[hi] - grid[-1]) / (grid[-1] - grid[-2])
    return out


def _label(value: float) -> str:
    return f"{value:.4g}" if abs(value) < 1e4 else f"{value:.0f}"


def plot_grid(frame: pd.DataFrame, grid: str, meta: dict, camera_pose: np.ndarray | None, out: Path) -> Path:
    """One grid's heat maps (a panel per term) to `out` (PNG)."""
    xcol, xlabel = AXES[grid]
    rows = frame[frame["grid"] == grid]
    xs, els = np.sort(rows[xcol].unique()), np.sort(rows["el"].unique())
    terms = [t for t in ("amim", "nfp", "frm", "r_s", "mine_nats") if t in rows.columns and rows[t].notna().any()]
    titles = _titles(meta)
    ncols = min(3, len(terms))  # a grid, not a strip: five panels in a row do not read at page width
    nrows = -(-len(terms) // ncols)
    fig, axes = plt.subplots(nrows, ncols, figsize=(4.3 * ncols, 3.9 * nrows + 0.9), squeeze=False)
    for ax in axes.flat[len(terms):]:
        ax.set_visible(False)
    for ax, term in zip(axes.flat, terms):
        z = np.full((len(els), len(xs)), np.nan)
        for _, r in rows.iterrows():
            z[np.searchsorted(els, r["el"]), np.searchsorted(xs, r[xcol])] = r[term]
        mesh = ax.imshow(z, origin="lower", cmap="viridis", aspect="auto", interpolation="nearest",
                         extent=(-0.5, len(xs) - 0.5, -0.5, len(els) - 0.5))
        fig.colorbar(mesh, ax=ax, fraction=0.046, pad=0.03)
        lo, hi = np.nanmin(z), np.nanmax(z)
        for i in range(len(els)):
            for j in range(len(xs)):
                if np.isfinite(z[i, j]):
                    light = hi > lo and (z[i, j] - lo) / (hi - lo) > 0.6
                    ax.text(j, i, _label(z[i, j]), ha="center", va="center", fontsize=7,
                            color="black" if light else "white")
        xlim, ylim = [-0.5, len(xs) - 0.5], [-0.5, len(els) - 0.5]
        if camera_pose is not None and len(camera_pose):
            px, py = _to_cells(camera_pose[:, POSE_INDEX[xcol]], xs), _to_cells(camera_pose[:, 2], els)
            stroke = [pe.Stroke(linewidth=3, foreground="black"), pe.Normal()]
            ax.plot(px, py, "-", color="#ff4f4f", lw=1.5, path_effects=stroke, label="eval camera path")
            start = meta.get("start_pose")
            if start is not None:
                sx, sy = _to_cells([start[POSE_INDEX[xcol]]], xs)[0], _to_cells([start[2]], els)[0]
                ax.plot(sx, sy, "s", color="#00e5ff", mec="black", ms=7, label="start pose (reset)")
            ax.plot(px[0], py[0], "o", color="white", mec="black", ms=6, label="after step 1")
            ax.plot(px[-1], py[-1], "*", color="#ffd400", mec="black", ms=11, label="final pose")
            xlim = [min(xlim[0], px.min() - 0.2), max(xlim[1], px.max() + 0.2)]
            ylim = [min(ylim[0], py.min() - 0.2), max(ylim[1], py.max() + 0.2)]
        ax.set_xlim(*xlim)
        ax.set_ylim(*ylim)
        ax.set(xlabel=xlabel, ylabel="elevation (deg; -90 = from above)", title=titles[term])
        ax.title.set_fontsize(9)
        ax.set_xticks(range(len(xs)), [f"{x:g}" for x in xs])
        ax.set_yticks(range(len(els)), [f"{e:g}" for e in els])
        ax.tick_params(labelsize=8)
    figure_legend(fig, axes.flat[:len(terms)], ncol=4)
    c = meta["centre_pose"]
    fixed = f"az = {c[1]:.1f} deg" if grid == "d_el" else f"d = {c[0]:.2f}"
    title = (f"{meta['run']} ({meta['task']}, eval step {meta['eval_step']:,}): {grid.replace('_', ' x ')} at {fixed} "
             f"({meta['centre']} of the eval camera); means over {meta['frames']} frames; decoder condition: "
             f"{meta['condition_used']}. Path projected on this plane; cells evenly spaced, the path interpolated "
             f"between grid values.")
    suptitle(fig, title, size=9)
    return save(fig, out.parent, out.stem, formats=("png",))[0]


def plot_viewmap(csv_path: str | Path, meta: dict, camera_pose: np.ndarray | None, out_dir: str | Path) -> list[Path]:
    """paper_figures/viewmap_<run>_<grid>.png for each grid in the CSV."""
    frame = pd.read_csv(csv_path)
    paths = []
    for grid in AXES:
        if (frame["grid"] == grid).any():
            paths.append(plot_grid(frame, grid, meta, camera_pose, Path(out_dir) / f"viewmap_{meta['run']}_{grid}.png"))
    return paths


def plot_frames(thumbs: dict, meta: dict, out_dir: str | Path) -> Path:
    """paper_figures/viewmap_<run>_frames.png: what the model saw at each pose of each grid (the
    episode's middle state), laid out as the heat maps are (elevation up, d or az across)."""
    grids = [g for g in AXES if any(k[0] == g for k in thumbs)]
    fig = plt.figure(figsize=(6.5 * len(grids), 4.8))
    sub = fig.subfigures(1, len(grids), squeeze=False)[0]
    for panel, grid in zip(sub, grids):
        xcol = AXES[grid][0]
        keys = [k for k in thumbs if k[0] == grid]
        xs = sorted({k[1 + POSE_INDEX[xcol]] for k in keys})
        els = sorted({k[3] for k in keys}, reverse=True)  # highest elevation on top, as the heat maps
        axes = panel.subplots(len(els), len(xs), squeeze=False)
        for key in keys:
            i, j = els.index(key[3]), xs.index(key[1 + POSE_INDEX[xcol]])
            axes[i][j].imshow(np.moveaxis(thumbs[key], 0, -1))
        for i, el in enumerate(els):
            for j, x in enumerate(xs):
                ax = axes[i][j]
                ax.set_xticks([])
                ax.set_yticks([])
                if i == len(els) - 1:
                    ax.set_xlabel(f"{x:g}", fontsize=8)
                if j == 0:
                    ax.set_ylabel(f"el {el:g}", fontsize=8)
        c = meta["centre_pose"]
        fixed = f"az = {c[1]:.1f} deg" if grid == "d_el" else f"d = {c[0]:.2f}"
        panel.suptitle(f"{grid.replace('_', ' x ')} at {fixed}: {AXES[grid][1]} across", fontsize=9)
    fig.suptitle(f"{meta['run']}: the frame of the episode's middle state at each pose", fontsize=10, y=1.06)
    out = Path(out_dir) / f"viewmap_{meta['run']}_frames.png"
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return out
