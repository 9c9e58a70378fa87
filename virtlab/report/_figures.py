"""Figures of a run: load curves, the paper's Fig. 4 / Fig. 5 panels, and cell shapes.

Plots only: every number comes from the Result tables (and, for the dense lines, from a summary
table over omega computed by the run layer).
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.collections import PolyCollection  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from ..run import Result  # noqa: E402

_DPI = 110


def _response(result: Result) -> tuple[str, str, str, str]:
    """Column names and labels of the load curve: force-strain (chain) or pressure-area strain."""
    if result.protocol.response == "force":
        return "strain", "force", "strain ξ = (R − R₀)/R₀", "force per cell F = dE/dR"
    return "area_strain", "pressure", "area strain σ = R²/R₀² − 1", "pressure P"


def _curves(ax, result: Result, boundary: pd.DataFrame | None) -> None:
    xcol, ycol, xlabel, ylabel = _response(result)
    colours = plt.cm.viridis(np.linspace(0.0, 0.9, len(result.protocol.omega)))
    for colour, (omega, rows) in zip(colours, result.curve.groupby("omega", sort=False)):
        y = rows[ycol].to_numpy(dtype=float)
        x = rows[xcol].to_numpy(dtype=float)
        unstable = (rows["stable"] == False).fillna(False).to_numpy(dtype=bool)  # noqa: E712  (nullable booleans)
        ax.plot(x, np.where(unstable, np.nan, y), color=colour, lw=1.4, label=f"ω = {omega:g}")
        if unstable.any():  # unstable states dashed (bridging one point into the stable neighbours)
            near = unstable | np.r_[unstable[1:], False] | np.r_[False, unstable[:-1]]
            ax.plot(x, np.where(near, y, np.nan), color=colour, lw=1.0, ls="--")
        end = rows[rows["failure_point"]]
        if len(end):
            ax.plot(end[xcol], end[ycol].to_numpy(dtype=float), "x", color=colour, ms=7, mew=2)
    if boundary is not None and len(boundary):
        fx = "failure_strain" if xcol == "strain" else "failure_area_strain"
        fy = "failure_force" if ycol == "force" else "failure_pressure"
        ax.plot(boundary[fx], boundary[fy].astype(float), "k--", lw=1, label="failure boundary (B = 0)")
    ax.axhline(0, color="0.7", lw=0.6)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.legend(fontsize=7, frameon=False)


def load_curve(result: Result, boundary: pd.DataFrame | None, path: Path) -> None:
    fig, ax = plt.subplots(figsize=(6, 4.2))
    _curves(ax, result, boundary)
    ax.set_title(f"{result.protocol.name}: {result.protocol.lattice.name} lattice ({result.solver_name} solver)")
    fig.subplots_adjust(left=0.12, right=0.97, top=0.92, bottom=0.13)
    fig.savefig(path, dpi=_DPI)
    plt.close(fig)


def paper_panels(result: Result, dense: pd.DataFrame | None, path: Path, companion: pd.DataFrame | None = None) -> None:
    """The four panels of the paper's Fig. 4 (chain) or Fig. 5 (square / hexagonal).

    Fig. 5 shows the square and hexagonal lattices together: ``companion`` is the dense summary of
    the other lattice, drawn dashed.
    """
    chain = result.protocol.response == "force"
    s = result.summary
    modulus, modulus_label = ("youngs_modulus", "Young's modulus Y") if chain else ("bulk_modulus", "bulk modulus K_A")
    strain_col, strain_label = ("failure_strain", "failure strain ξ_m") if chain else ("failure_area_strain", "failure area strain σ_m")
    strength, strength_label = ("failure_force", "pull-off force F_m") if chain else ("failure_pressure", "failure pressure P_m")
    fig, axes = plt.subplots(2, 2, figsize=(9, 7))
    for ax, (col, label), tag in zip(
        axes.flat[[0, 2, 3]], [(modulus, modulus_label), (strain_col, strain_label), (strength, strength_label)], "acd"
    ):
        if dense is not None:
            ax.plot(dense["omega"], dense[col].astype(float), "-", color="C0", lw=1.2, label=f"{result.protocol.lattice.name} lattice (dense ω)")
        ax.plot(s["omega"], s[col].astype(float), "o", color="C1", ms=5, label="protocol's omega")
        if companion is not None:
            ax.plot(companion["omega"], companion[col].astype(float), "--", color="0.4", lw=1.1,
                    label=f"{companion['lattice'].iloc[0]} lattice (analytic)")
        ax.set_xlabel("adhesion potential ω")
        ax.set_ylabel(label)
        ax.set_title(f"({tag})", loc="left", fontsize=9)
        ax.legend(fontsize=7, frameon=False)
    _curves(axes[0, 1], result, dense)
    if companion is not None:
        fx, fy = ("failure_strain", "failure_force") if chain else ("failure_area_strain", "failure_pressure")
        axes[0, 1].plot(companion[fx], companion[fy].astype(float), ":", color="0.4", lw=1.1,
                        label=f"failure boundary, {companion['lattice'].iloc[0]}")
        axes[0, 1].legend(fontsize=7, frameon=False)
    axes[0, 1].set_title("(b)", loc="left", fontsize=9)
    figure = "Fig. 4" if chain else "Fig. 5"
    fig.suptitle(f"{figure} of the seed paper, recomputed: {result.protocol.lattice.name} lattice", fontsize=11)
    fig.subplots_adjust(left=0.08, right=0.98, top=0.92, bottom=0.08, wspace=0.25, hspace=0.3)
    fig.savefig(path, dpi=_DPI)
    plt.close(fig)


def _lattice_vectors(lattice: str, spacing: float) -> list[np.ndarray]:
    if lattice == "chain":
        return [np.array([spacing, 0.0])]
    if lattice == "square":
        return [np.array([spacing, 0.0]), np.array([0.0, spacing])]
    return [np.array([spacing, 0.0]), np.array([0.5 * spacing, 0.5 * np.sqrt(3.0) * spacing])]


def shapes(result: Result, path: Path, max_rows: int = 3) -> None:
    """Cell outlines at a few loads (one row per omega), with the neighbours they adhere to in grey."""
    runs = [r for r in result.runs if r.shapes]
    if not runs:
        return
    step = max(1, int(np.ceil(len(runs) / max_rows)))
    runs = runs[::step][:max_rows]
    lattice = result.protocol.lattice.name
    fig, axes = plt.subplots(len(runs), 1, figsize=(9, 2.4 * len(runs)), squeeze=False)
    for ax, scene_run in zip(axes[:, 0], runs):
        width = 1.25 * max(max(np.ptp(s.outline[:, 0]), s.spacing) for s in scene_run.shapes) + 0.4
        for j, shape in enumerate(scene_run.shapes):
            centre = np.array([j * width, 0.0])
            vectors = _lattice_vectors(lattice, shape.spacing)
            offsets = [v * sign for v in vectors for sign in (1, -1)]
            if lattice == "hexagonal":
                offsets += [vectors[0] - vectors[1], vectors[1] - vectors[0]]
            window = 0.46 * width
            outline = shape.outline[:: max(1, len(shape.outline) // 240)]
            neighbours = [np.clip(outline + off, -window, window) + centre for off in offsets]
            ax.add_collection(PolyCollection(neighbours, facecolors="0.88", edgecolors="0.6", linewidths=0.5))
            ax.add_collection(PolyCollection([outline + centre], facecolors="#c6dbef", edgecolors="#08519c", linewidths=1.2))
            ax.text(centre[0], 0.5 * width, f"{shape.label}, R = {shape.spacing:.4g}", ha="center", va="bottom", fontsize=7)
        ax.set_aspect("equal")
        ax.set_xlim(-0.5 * width, (len(scene_run.shapes) - 0.5) * width)
        ax.set_ylim(-0.5 * width, 0.62 * width)
        ax.set_xticks([])
        ax.set_yticks([])
        ax.set_ylabel(f"ω = {scene_run.scene.adhesion:g}")
    fig.subplots_adjust(left=0.05, right=0.99, top=0.99, bottom=0.01, hspace=0.05)
    fig.savefig(path, dpi=_DPI)
    plt.close(fig)


def pressure_difference(result: Result, path: Path) -> None:
    """Delta p (the area multiplier) along the load, one line per omega; unstable states hollow."""
    xcol, _, xlabel, _ = _response(result)
    fig, ax = plt.subplots(figsize=(6, 4.2))
    for omega, rows in result.curve.groupby("omega", sort=False):
        line, = ax.plot(rows[xcol], rows["pressure_difference"], lw=1.4, label=f"ω = {omega:g}")
        stable = rows["stable"]
        if stable.notna().any():
            bad = rows[stable.fillna(True) == False]  # noqa: E712  (nullable booleans)
            ax.plot(bad[xcol], bad["pressure_difference"], "o", mfc="none", color=line.get_color(), ms=4)
    ax.set_xlabel(xlabel)
    ax.set_ylabel("Δp (area multiplier, Ω = E + γL + Δp A)")
    ax.set_title(f"{result.protocol.name}: v = {result.protocol.reduced_volume:g}; hollow = unstable")
    ax.legend(fontsize=7, frameon=False)
    fig.subplots_adjust(left=0.14, right=0.97, top=0.92, bottom=0.13)
    fig.savefig(path, dpi=_DPI)
    plt.close(fig)
