"""Reports of the periodic phases: tables (CSV + Markdown) beside the seed paper's numbers, and figures.

No physics here: every number comes from :mod:`._chain` (continuation of KKT points) or
:mod:`virtlab.estimates` (the paper's geometric estimates, Eqs. 44-46).
"""

from __future__ import annotations

import csv
import math
import pathlib
import time

import numpy as np

from .. import estimates
from ._chain import StateSummary, follow_in_spacing, lowest_along, spacing_edge, staircase_at, summarise
from ._problem import PeriodicProblem

OMEGA = 4.0
VOLUME = 0.8


def _write_csv(path: pathlib.Path, rows: list[dict]) -> None:
    with path.open("w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)


def _row(branch: str, s: StateSummary) -> dict:
    return {
        "branch": branch,
        "spacing": f"{s.spacing:.8f}",
        "reduced_volume": f"{s.volume:.6f}",
        "energy_per_cell": f"{s.energy:.8f}",
        "force_dE_dR": f"{s.force:.6f}",
        "pressure_difference": f"{s.pressure_difference:.6f}",
        "line_tension": f"{s.line_tension:.6f}",
        "index": s.index,
        "stability": s.stability,
        "lowest_eigenvalue": f"{s.lowest_eigenvalue:.6g}",
        "contact_length": f"{s.contact_length:.6f}",
        "tilt_rad": " ".join(f"{t:.5f}" for t in s.tilt),
    }


def staircase_study(volume: float, adhesion: float, order: int):
    """Staircase at (v, omega): its branch in R from 1.3 down through the fold, and its least energy."""
    problem = PeriodicProblem("chain", 1, order=order)
    start, pitchfork = staircase_at(problem, volume, adhesion)
    branch = follow_in_spacing(problem, start, towards=spacing_edge(volume) - 0.1, max_points=160)
    low, how = lowest_along(problem, branch)
    return problem, start, pitchfork, branch, low, how


def chain_report(out: pathlib.Path, orders=(16, 24)) -> dict:
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.time()
    results = {}
    for order in orders:
        results[order] = staircase_study(VOLUME, OMEGA, order)
    problem, start, pitchfork, branch, low, how = results[orders[-1]]
    coarse = results[orders[0]][4]
    rows = [_row("staircase", summarise(problem, bp)) for bp in branch.points]
    _write_csv(out / "staircase_branch.csv", rows)
    bif_r = [e for e in branch.bifurcations]
    st = estimates.chain_stadium(VOLUME, OMEGA)
    r_s = spacing_edge(VOLUME)
    lows = summarise(problem, low)
    lowc = summarise(results[orders[0]][0], coarse)
    turn = bif_r[0].at.point.spacing if bif_r else float("nan")
    turn_c = results[orders[0]][3].bifurcations[0].at.point.spacing if results[orders[0]][3].bifurcations else float("nan")
    s13 = summarise(problem, start)
    comparison = [
        ("R_s (Eq. 44), stadium spacing", "1.1056", f"{r_s:.6f}", "exact formula", "-"),
        ("E_t (Eq. 45), stadium energy per cell", "0.06", f"{st.energy:.6f}", "exact formula", "-"),
        ("staircase: spacing of least energy (Fig. 12a, point a)", "1.11", f"{lows.spacing:.6f}",
         f"N+1 = {orders[-1] + 1} nodes/piece ({orders[0] + 1}: {lowc.spacing:.6f})", f"{lows.spacing - 1.11:+.4f}"),
        ("staircase: where the branch turns (pitchfork with the D2 branch)", "-", f"{turn:.9f}",
         f"{orders[0] + 1}: {turn_c:.9f}", f"{turn - r_s:+.2e} vs R_s"),
        ("staircase: energy at its least (per cell)", "~0.06 (Fig. 13)", f"{lows.energy:.6f}",
         f"{orders[0] + 1}: {lowc.energy:.6f}", f"{lows.energy - st.energy:+.4f} vs E_t"),
        ("staircase: dp (Omega = E + gamma L + dp A)", "2.48", f"{lows.pressure_difference:.4f}",
         f"{orders[0] + 1}: {lowc.pressure_difference:.4f}", f"{lows.pressure_difference - 2.48:+.3f}"),
        ("staircase: dE/dR at its least energy", "0 (optimum)", f"{lows.force:.4f}", "", "branch ends in a fold, F != 0"),
        ("staircase: stability (constrained Hessian index)", "stable", lows.stability, "", ""),
        ("staircase at R = 1.3: E, dp, tilt", "-", f"{s13.energy:.5f}, {s13.pressure_difference:.4f}, {s13.tilt[0]:.4f} rad", "", ""),
        ("pitchfork of the D2 branch in v at R = 1.3 (tilt mode)", "-", f"v = {pitchfork.at.point.volume:.8f}", "", ""),
    ]
    _write_csv(out / "paper_comparison.csv", [dict(zip(["quantity", "paper", "computed", "resolution", "discrepancy"], c)) for c in comparison])
    md = ["# Chain at omega = 4, v = 0.8 (seed paper Sec. IV.C, Figs. 12-13)", "",
          f"Written by `virtlab.phases.write_phase_reports` in {time.time() - t0:.0f} s.", "",
          "| quantity | paper | computed | resolution | discrepancy |", "|---|---|---|---|---|"]
    md += [f"| {' | '.join(c)} |" for c in comparison]
    md += ["", f"Branch stopped: {branch.stopped}.", "",
           "Events on the staircase branch in R: " + ", ".join(f"{e.kind} at R = {e.at.point.spacing:.8f} (index {e.at.index})" for e in branch.events), "",
           "Sign convention: Omega = E + gamma L + dp A (paper Eq. 2), dp = -dE/dA0.  The staircase's computed dp is "
           "positive like the paper's 2.48, so the paper's dp appears to use the same convention.", ""]
    (out / "README.md").write_text("\n".join(md))
    _figure_branch(out / "staircase_E_of_R.png", problem, branch, r_s, st.energy)
    return {"staircase_least": lows, "turning_spacing": turn, "stadium": st}


def _figure_branch(path, problem, branch, r_s, e_t) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    r = np.array([bp.point.spacing for bp in branch.points])
    e = np.array([problem.energy_per_cell(bp.point) for bp in branch.points])
    idx = np.array([bp.index for bp in branch.points])
    fig, ax = plt.subplots(figsize=(5, 3.5))
    ax.plot(r, e, "-", color="0.6", lw=1)
    ax.plot(r[idx == 0], e[idx == 0], "o", ms=3, label="staircase, stable")
    if np.any(idx > 0):
        ax.plot(r[idx > 0], e[idx > 0], "x", ms=4, label="saddle")
    ax.axvline(r_s, ls=":", color="k", label="R_s (Eq. 44)")
    ax.plot([r_s], [e_t], "s", color="r", label="stadium E_t (Eq. 45)")
    ax.set_xlim(r_s - 0.01, 1.2)
    ax.set_ylim(0, max(0.6, e_t * 2))
    ax.set_xlabel("R")
    ax.set_ylabel("E per cell")
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def optimum_volume_report(out: pathlib.Path, adhesion: float = OMEGA, volumes=(0.6, 0.65, 0.7, 0.72, 0.74, 0.75, 0.76, 0.78, 0.8, 0.85), order: int = 16) -> dict:
    """Least staircase energy over R, against v (Eq. 46: the stadium energy E_t(v) is least at v*)."""
    out.mkdir(parents=True, exist_ok=True)
    rows = []
    for v in volumes:
        try:
            problem, start, pitchfork, branch, low, how = staircase_study(v, adhesion, order)
            s = summarise(problem, low)
            rows.append({"reduced_volume": v, "least_energy": f"{s.energy:.6f}", "at_spacing": f"{s.spacing:.6f}", "how": how,
                         "R_s": f"{spacing_edge(v):.6f}", "stadium_E_t": f"{estimates.chain_stadium(v, adhesion).energy:.6f}",
                         "dp": f"{s.pressure_difference:.4f}", "stability": s.stability})
        except Exception as err:  # noqa: BLE001  -- a failed point is reported, not hidden
            rows.append({"reduced_volume": v, "least_energy": "", "at_spacing": "", "how": f"failed: {err}", "R_s": f"{spacing_edge(v):.6f}",
                         "stadium_E_t": f"{estimates.chain_stadium(v, adhesion).energy:.6f}", "dp": "", "stability": ""})
    _write_csv(out / "least_energy_vs_volume.csv", rows)
    ok = [r for r in rows if r["least_energy"]]
    v_star = estimates.optimal_reduced_volume(adhesion)
    best = min(ok, key=lambda r: float(r["least_energy"])) if ok else None
    md = [f"# Optimum volume at omega = {adhesion:g} (Eq. 46, Fig. 14)", "",
          f"v* = (2 sqrt(omega) - 1)/omega = {v_star:.6f}.  Simulated: least staircase energy over R for each v "
          f"(N+1 = {order + 1} nodes per piece); minimum over the sampled v at v = {best['reduced_volume'] if best else 'n/a'}.", "",
          "| v | least E (staircase) | at R | how | R_s | E_t (Eq. 45) | dp | stability |", "|---|---|---|---|---|---|---|---|"]
    md += [f"| {r['reduced_volume']} | {r['least_energy']} | {r['at_spacing']} | {r['how']} | {r['R_s']} | {r['stadium_E_t']} | {r['dp']} | {r['stability']} |" for r in rows]
    (out / "README.md").write_text("\n".join(md) + "\n")
    return {"rows": rows, "v_star": v_star}


def write_phase_reports(out_root: pathlib.Path) -> dict:
    """Write ``reports/phases_chain/`` and ``reports/phases_optimum_volume/`` under ``out_root``."""
    out_root = pathlib.Path(out_root)
    return {
        "chain": chain_report(out_root / "reports" / "phases_chain"),
        "optimum_volume": optimum_volume_report(out_root / "reports" / "phases_optimum_volume"),
    }
