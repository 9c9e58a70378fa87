"""Reports: four neighbours (square lattice) against six (hexagonal) as v falls (Fig. 15), and the square phase map.

No physics here: every number comes from :mod:`._square_hex`.
"""

from __future__ import annotations

import math
import pathlib
import time

import numpy as np

from ._reports import _md_table, _write_csv
from ._square_hex import LatticeState, compare_square_hexagonal, hexagonal_optimum, lowest_physical, square_optimum, square_phase_map

OMEGA = 4.0
VOLUMES = (0.86, 0.88, 0.9, 0.91, 0.92, 0.93, 0.94, 0.95, 0.96, 0.97, 0.98)
PAPER = {"v_transition": 0.92, "hex_R": 1.77, "hex_v": 0.90, "rhombus_R": 1.774}


def _state_cells(prefix: str, s: LatticeState | None, failure: str = "") -> dict:
    if s is None:
        return {f"{prefix} R*": "", f"{prefix} E": "", f"{prefix} dp": "", f"{prefix} shape": f"not found: {failure[:60]}", f"{prefix} stable": "",
                f"{prefix} overlap": ""}
    return {
        f"{prefix} R*": f"{s.spacing:.6f}",
        f"{prefix} E": f"{s.energy:.6f}",
        f"{prefix} dp": f"{s.pressure_difference:.3f}",
        f"{prefix} shape": f"{s.shape}, {s.neighbours_touching} neighbours",
        f"{prefix} stable": "yes" if s.stable else f"no (index {s.index})",
        f"{prefix} overlap": f"OVERLAP {s.overlap_depth:.3f}" if s.overlaps else "none",
    }


def square_hex_report(out: pathlib.Path, volumes=VOLUMES, adhesion: float = OMEGA, orders=(12, 16)) -> dict:
    """Square (rhombus / D4) against hexagonal least-energy states over v at omega = 4 (Fig. 15)."""
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.time()
    coarse, fine = orders
    cmp = compare_square_hexagonal(volumes, adhesion, order=fine)
    res = f"N+1 = {fine + 1} nodes/piece"
    rows = []
    for v in sorted(volumes):
        sq, hx = cmp.square.get(v), cmp.hexagonal.get(v)
        row = {"v": v}
        row.update(_state_cells("square", sq, cmp.failures.get(("square", v), "")))
        row["square gap to diagonal neighbour"] = f"{sq.neighbour_gap:+.4f}" if sq else ""
        row.update(_state_cells("hex", hx, cmp.failures.get(("hexagonal", v), "")))
        row["hex contacts"] = " ".join(f"{b:.4f}" for b in hx.contact_lengths) if hx else ""
        row["hex contact curvature (max dev. from chord)"] = f"{hx.contact_straightness:.2e}" if hx else ""
        row["E_hex - E_square"] = f"{hx.energy - sq.energy:+.6f}" if sq and hx else ""
        row["lowest physical state"] = lowest_physical(sq, hx)
        rows.append(row)
    _write_csv(out / "states_vs_volume.csv", rows)
    # resolution check at the crossing and the hexagonal state at v = 0.90
    checks = {}
    if np.isfinite(cmp.crossing):
        sq_c, hx_c = square_optimum(cmp.crossing, adhesion, order=coarse), hexagonal_optimum(cmp.crossing, adhesion, order=coarse)
        checks["crossing"] = (cmp.crossing_states, (sq_c, hx_c))
    hx90 = cmp.hexagonal.get(PAPER["hex_v"])
    hx90c = hexagonal_optimum(PAPER["hex_v"], adhesion, order=coarse) if hx90 else None
    sq90 = cmp.square.get(PAPER["hex_v"])
    sq94 = cmp.square.get(0.94)
    r_min = math.sqrt(2 * math.pi * PAPER["hex_v"] / math.sqrt(3))
    both = f"{res} (N+1 = {coarse + 1} in brackets)"
    comp = []
    if "crossing" in checks:
        (sf, hf), (sc, hc) = checks["crossing"]
        comp += [
            ("v where E(hexagonal) = E(square) (four -> six neighbours)", f"{PAPER['v_transition']} (six below)", f"{cmp.crossing:.6f} (six ABOVE)", res,
             f"{cmp.crossing - PAPER['v_transition']:+.4f}; opposite sense: the hexagonal state is lower for v > crossing"),
            ("E at the crossing: square / hexagonal", "-", f"{sf.energy:.10f} ({sc.energy:.10f}) / {hf.energy:.10f} ({hc.energy:.10f})", both,
             f"resolution: |dE| = {abs(sf.energy - sc.energy):.1e} / {abs(hf.energy - hc.energy):.1e}"),
            ("states at the crossing", "-", f"square {sf.shape} R = {sf.spacing:.6f}; hexagonal {hf.shape} R = {hf.spacing:.6f}", res, ""),
        ]
    else:
        comp += [("v where E(hexagonal) = E(square)", f"{PAPER['v_transition']}", "no crossing in the grid", res, "")]
    if np.isfinite(cmp.touching):
        ts = cmp.touching_state
        comp += [("v where the rhombus's two untouched (diagonal) neighbours touch it", f"< {PAPER['v_transition']}", f"{cmp.touching:.6f}", res,
                  f"{cmp.touching - PAPER['v_transition']:+.4f}; below it the rhombus overlaps them (unphysical); R* = {ts.spacing:.6f} there")]
    if sq94:
        comp += [("rhombus optimum at v = 0.94 (Fig. 15a)", "1.774", f"{sq94.spacing:.7f}, {sq94.shape}, E = {sq94.energy:.7f}", res, f"{sq94.spacing - 1.774:+.1e}")]
    if hx90:
        comp += [
            ("hexagonal optimum at v = 0.90: R*", f"{PAPER['hex_R']}", f"{hx90.spacing:.7f} ({hx90c.spacing:.7f})", both, f"{hx90.spacing - PAPER['hex_R']:+.4f}"),
            ("smallest hexagonal R holding area 0.9 pi without overlap, sqrt(2 pi v / sqrt 3)", "-", f"{r_min:.6f}", "closed form",
             f"the paper's R = 1.77 gives (sqrt3/2) R^2 = {math.sqrt(3) / 2 * 1.77 ** 2:.4f} < 0.9 pi = {0.9 * math.pi:.4f} per cell"),
            ("hexagonal at v = 0.90: E, dp, stability", "stable", f"{hx90.energy:.7f} ({hx90c.energy:.7f}), {hx90.pressure_difference:.4f}, "
             f"{'stable' if hx90.stable else 'unstable'}", both, f"min eigenvalue {hx90.lowest_eigenvalue:.3f} (R free: {hx90.lowest_eigenvalue_free_spacing:.3f})"),
            ("hexagonal at v = 0.90: shape, contact lengths", "six contacts, D2", f"{hx90.shape}; {' '.join(f'{b:.4f}' for b in hx90.contact_lengths)}", res,
             "one contact pair much shorter"),
            ("hexagonal at v = 0.90: contacts curved (largest distance from chord)", "clearly curved", f"{hx90.contact_straightness:.5f}", res,
             f"{hx90.contact_straightness / max(hx90.contact_lengths):.1%} of the longest contact"),
            ("hexagonal at v = 0.90: overlap with neighbours", "-", "none" if not hx90.overlaps else f"{hx90.overlap_depth:.3e}", res, ""),
        ]
    if sq90 and hx90:
        comp += [("square (rhombus) at v = 0.90: E, overlap", "-", f"{sq90.energy:.6f}, " + (f"OVERLAP depth {sq90.overlap_depth:.4f}" if sq90.overlaps else "none"), res,
                  f"E_hex - E_square = {hx90.energy - sq90.energy:+.4f}")]
    comp_rows = [dict(zip(["quantity", "paper", "computed", "resolution", "discrepancy / note"], r)) for r in comp]
    _write_csv(out / "paper_comparison.csv", comp_rows)
    _figure_energies(out / "energy_vs_volume.png", cmp)
    _figure_shapes(out / "shapes_v090.png", cmp, adhesion)
    hex_fail = [v for (lat, v) in cmp.failures if lat == "hexagonal"]
    md = [f"# Four neighbours (square) against six (hexagonal) as v falls, omega = {adhesion:g} (seed paper Fig. 15)", "",
          f"`virtlab.phases.write_phase_reports`, {time.time() - t0:.0f} s. One cell per period, equal periods; each state is the least energy over R "
          "at fixed area pi v (F = dE/dR = 0), stable (constrained Hessian positive at fixed R and with R free) and checked for overlap of the "
          "outline with its periodic images (a polygon test, 2 images each way).", "",
          "| quantity | paper | computed | resolution | discrepancy / note |", "|---|---|---|---|---|"]
    md += [f"| {' | '.join(r.values())} |" for r in comp_rows]
    md += ["", "## States over v", ""] + _md_table(rows)
    md += ["", "## Findings", "",
           "* **No four-to-six transition by energy near 0.92.** Where both exist and neither overlaps (0.91 <= v <= 0.98), the square",
           "  state is far lower than the hexagonal one for v < 0.96 (0.012 against 1.19 at v = 0.92). The energies cross at",
           f"  v = {cmp.crossing:.4f}, in the opposite sense to the paper: above it the hexagonal state (near-D6, six equal contacts) is lower, because",
           "  near the circle (v -> 1) six short contacts cost less bending than four. The square state is the rhombus (contacts turned)",
           "  for v <= 0.94 and the D4 cell with straight contacts for v >= 0.95.",
           f"* **With overlapping states excluded**, the lowest physical state switches from four to six neighbours at v = {cmp.touching:.4f}",
           "  (paper: 0.92), where the rhombus starts to overlap its diagonal neighbours; the hexagonal state there is 1.5 higher in energy.",
           f"* **What does happen near 0.92 is geometric.** The rhombus's diagonal neighbours, the paper's 'two untouched neighbours', touch it at",
           f"  v = {cmp.touching:.4f}. Below that the rhombus overlaps them (flagged and excluded); the model has no non-overlap constraint, so the",
           "  state the paper describes (the two neighbours adhere) would need a contact graph with six contacts on a square-derived lattice,",
           "  i.e. a sheared lattice with a free angle. That is not computed here: the hexagonal lattice below has the angle fixed at pi/3.",
           "* **The hexagonal state at v = 0.90** is stable and does not overlap; it has D2 symmetry, two long contact pairs and one short pair,",
           "  and curved contacts, as the paper says. But its period is larger than the paper's 1.77, and must be: a hexagonal lattice",
           f"  of period 1.77 has less area per cell than 0.9 pi, so R >= {r_min:.4f} without overlap.",
           f"* The short contact pair of the hexagonal state shrinks as v falls and vanishes near v = 0.885; below it the state is not found "
           f"({', '.join(f'v = {v}' for v in sorted(hex_fail)) or 'none'}): the walk in v stops where a contact's length reaches zero.",
           "",
           "Method: `virtlab.phases._descent.descend` (projected saddle-free Newton on the constraint manifold, with R an unknown,",
           "then Newton on the KKT system extended by F = 0). Square: kicked from the D4 saddle along its unstable mode. Hexagonal: walked in v",
           "from the dp = 0 D6 cell at R = 1.9 (v = 0.973), kicked along any unstable mode, and at each v tested by kicks along the three",
           "softest modes for a lower minimum.",
           "", "Files: `states_vs_volume.csv`, `paper_comparison.csv`, `energy_vs_volume.png`, `shapes_v090.png`.", ""]
    (out / "README.md").write_text("\n".join(md) + "\n")
    return {"crossing": cmp.crossing, "touching": cmp.touching, "hex_090": hx90, "comparison": cmp}


def _figure_energies(path, cmp) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5.5, 4))
    for name, states, colour in (("square lattice", cmp.square, "C0"), ("hexagonal lattice", cmp.hexagonal, "C1")):
        vs = sorted(v for v, s in states.items() if s is not None)
        e = [states[v].energy for v in vs]
        ax.plot(vs, e, "-", color=colour, label=name)
        ok = [v for v in vs if states[v].physical]
        bad = [v for v in vs if not states[v].physical]
        ax.plot(ok, [states[v].energy for v in ok], "o", color=colour, ms=4)
        if bad:
            ax.plot(bad, [states[v].energy for v in bad], "x", color="r", ms=7, label=f"{name}: overlaps neighbours")
    if np.isfinite(cmp.crossing):
        ax.axvline(cmp.crossing, color="k", ls=":", lw=1, label=f"energies cross, v = {cmp.crossing:.4f}")
    if np.isfinite(cmp.touching):
        ax.axvline(cmp.touching, color="C2", ls="--", lw=1, label=f"rhombus touches diagonal neighbours, v = {cmp.touching:.4f}")
    ax.axvline(0.92, color="grey", ls="-", lw=0.5, label="paper: four -> six below v = 0.92")
    ax.set_yscale("log")
    ax.set_xlabel("v")
    ax.set_ylabel("least E per cell over R")
    ax.legend(fontsize=6)
    ax.set_title(f"omega = {cmp.adhesion:g}, N+1 = {cmp.order + 1}", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def _tile(ax, state: LatticeState, adhesion: float, title: str) -> None:
    from ._problem import PeriodicProblem
    from ._square_hex import lattice_vectors

    pr = PeriodicProblem(state.lattice, 1, order=state.order)
    pr.start_from_dp_zero(1.9 if state.lattice == "hexagonal" else 1.8, adhesion)  # windings and gauge only
    pt = state.point
    a1, a2 = lattice_vectors(pr, pt.spacing)
    outline = pr.outlines(pt)[0]
    for i in range(-1, 2):
        for j in range(-1, 2):
            s = i * a1 + j * a2
            ax.plot(outline[:, 0] + s[0], outline[:, 1] + s[1], "-", color="C3" if (i, j) == (0, 0) else "C0", lw=1)
    ax.set_aspect("equal")
    ax.axis("off")
    ax.set_title(title, fontsize=7)


def _figure_shapes(path, cmp, adhesion) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    panels = []
    for v in (0.94, 0.90):
        if cmp.square.get(v):
            s = cmp.square[v]
            panels.append((s, f"square, v = {v}: {s.shape}, R = {s.spacing:.4f}" + (" OVERLAPS" if s.overlaps else "")))
    if cmp.hexagonal.get(0.9):
        s = cmp.hexagonal[0.9]
        panels.append((s, f"hexagonal, v = 0.9: {s.shape}, R = {s.spacing:.4f} (paper 1.77)"))
    fig, axes = plt.subplots(1, len(panels), figsize=(4 * len(panels), 4))
    for ax, (s, title) in zip(np.atleast_1d(axes), panels):
        _tile(ax, s, adhesion, title)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def square_map_report(out: pathlib.Path, volumes=(0.86, 0.9, 0.94, 0.98), adhesions=(3.0, 4.0, 6.0, 8.0), order: int = 12) -> list[dict]:
    """Phase map over (v, omega): the square lattice's stable optimum, the hexagonal one, and the lowest physical state."""
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.time()
    raw = square_phase_map(volumes, adhesions, order=order)
    rows = []
    for r in raw:
        row = {"omega": r["omega"], "v": r["v"]}
        row.update(_state_cells("square", r["square"], r["square_failure"]))
        row.update(_state_cells("hex", r["hexagonal"], r["hexagonal_failure"]))
        row["lowest physical state"] = r["lowest"]
        rows.append(row)
    _write_csv(out / "square_phase_map.csv", rows)
    _figure_map(out / "square_phase_map.png", raw)
    md = [f"# Square-lattice phase map over (v, omega) (N+1 = {order + 1}, one cell per period, equal periods)", "",
          f"`virtlab.phases.write_phase_reports`, {time.time() - t0:.0f} s. At each point: the stable least-energy state over R of the square lattice",
          "(rhombus: contacts turned; D4: symmetric, straight contacts) and of the hexagonal lattice (six-neighbour), each checked for",
          "overlap with its periodic images. 'lowest physical state' is the lower of the two that are stable and do not overlap.",
          "The paper gives only omega = 4: rhombus at v = 0.94, six neighbours at v = 0.90.", ""]
    md += _md_table(rows)
    md += ["", "Files: `square_phase_map.csv`, `square_phase_map.png`.", ""]
    (out / "README.md").write_text("\n".join(md) + "\n")
    return rows


def _figure_map(path, raw) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    styles = {"square: rhombus": ("s", "C0"), "square: D4": ("s", "C2"), "none": ("x", "r"), "hexagonal: D6": ("h", "C1"),
              "hexagonal: D2 (one contact pair shorter)": ("h", "C4"), "hexagonal: equal curved contacts": ("h", "C5")}
    fig, ax = plt.subplots(figsize=(5.5, 4))
    seen = set()
    for r in raw:
        label = r["lowest"]
        marker, colour = styles.get(label, ("h", "C7"))
        ax.plot(r["v"], r["omega"], marker, color=colour, ms=11, label=label if label not in seen else None)
        seen.add(label)
        sq = r["square"]
        if sq is not None and sq.overlaps:
            ax.annotate("rhombus overlaps", (r["v"], r["omega"]), textcoords="offset points", xytext=(-20, 9), fontsize=5)
    ax.set_xlabel("v")
    ax.set_ylabel("omega")
    ax.set_title("lowest stable, non-overlapping state (square lattice vs hexagonal)", fontsize=7)
    ax.set_xlim(0.84, 1.0)
    ax.set_ylim(2.5, 9.5)
    fig.legend(fontsize=6, loc="upper center", ncol=3)
    fig.tight_layout(rect=(0, 0, 1, 0.9))
    fig.savefig(path, dpi=120)
    plt.close(fig)
