"""Reports of virtual experiments (plate compression, doublet separation): force curves, shapes, an animation.

Presentation only: every number comes from a :class:`virtlab.clusters.ExperimentResult`; sentences are generated
from the numbers.  Stable states are drawn solid, unstable ones hollow.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ._tables import markdown_table, number

DPI = 150


def _figure(*args, **kwargs):
    from matplotlib.figure import Figure  # no pyplot, no backend change

    return Figure(*args, **kwargs)


def _load_label(study) -> str:
    return "plate gap h  [r]" if study.kind == "plate_compression" else "extension d − d₀  [r]"


def _force_figure(result, path: Path) -> None:
    t = result.tables["states"]
    key = "gap" if result.study.kind == "plate_compression" else "extension"
    fig = _figure(figsize=(6.4, 4.2), layout="constrained")
    ax = fig.subplots()
    ax.plot(t[key], t["force"], "-", color="C0", lw=1.2)
    st, un = t[t["stable"]], t[~t["stable"]]
    ax.plot(st[key], st["force"], "o", color="C0", ms=4, label="stable (index 0)")
    if len(un):
        ax.plot(un[key], un["force"], "o", mfc="none", color="C3", ms=5, label="unstable")
    ax.set_xlabel(_load_label(result.study))
    ax.set_ylabel("plate force F = −dE/dh  [κ/r²]" if key == "gap" else "pull F = dE/dd  [κ/r²]")
    if key == "gap":
        ax.invert_xaxis()
        ax.set_yscale("log") if (t["force"] > 0).all() and t["force"].max() > 30 * max(t["force"].min(), 1e-12) else None
    ax.set_title(_title(result), fontsize=10)
    ax.legend(fontsize=8)
    fig.savefig(path, dpi=DPI)


def _draw(ax, frame, lims) -> None:
    for cell in frame.cells:
        ax.fill(cell[:, 0], cell[:, 1], color="#cfe3f3" if frame.stable else "#f3d9cf", lw=0)
        ax.plot(cell[:, 0], cell[:, 1], "-", color="k", lw=0.8)
    for c in frame.contacts:
        ax.plot(c[:, 0], c[:, 1], "-", color="C3", lw=2)
    for y in frame.plates:
        ax.axhline(y, color="0.3", lw=3)
    ax.set_xlim(*lims[0])
    ax.set_ylim(*lims[1])
    ax.set_aspect("equal")
    ax.set_xticks([])
    ax.set_yticks([])


def _limits(frames):
    pts = np.vstack([c for f in frames for c in f.cells])
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    pad = 0.15 * float(np.max(hi - lo))
    return (lo[0] - pad, hi[0] + pad), (lo[1] - pad, hi[1] + pad)


def _pick(frames, count=6):
    if len(frames) <= count:
        return list(frames)
    idx = np.unique(np.linspace(0, len(frames) - 1, count).round().astype(int))
    return [frames[i] for i in idx]


def _shapes_figure(result, path: Path) -> None:
    frames = _pick(result.frames)
    lims = _limits(result.frames)
    fig = _figure(figsize=(2.2 * len(frames), 2.6), layout="constrained")
    axes = np.atleast_1d(fig.subplots(1, len(frames)))
    name = "h" if result.study.kind == "plate_compression" else "d − d₀"
    for ax, f in zip(axes, frames):
        _draw(ax, f, lims)
        ax.set_title(f"{name} = {f.load:.4g}\nF = {f.force:.3g}{'' if f.stable else ' (unstable)'}", fontsize=8)
    fig.savefig(path, dpi=DPI)


def _animation(result, path: Path) -> None:
    from matplotlib.animation import FuncAnimation, PillowWriter

    lims = _limits(result.frames)
    fig = _figure(figsize=(4, 3), layout="constrained")
    ax = fig.subplots()
    name = "h" if result.study.kind == "plate_compression" else "d − d₀"

    def draw(i):
        ax.clear()
        f = result.frames[i]
        _draw(ax, f, lims)
        ax.set_title(f"{name} = {f.load:.4g}, F = {f.force:.3g}", fontsize=9)
    anim = FuncAnimation(fig, draw, frames=len(result.frames))
    anim.save(path, writer=PillowWriter(fps=4), dpi=80)


def _cluster_label(spec: dict) -> str:
    shape = spec["shape"]
    if shape == "chain":
        return f"chain of {spec['cells']}"
    if shape == "square":
        return f"{spec['size']}×{spec['size']} square stack"
    if shape == "hexagonal":
        return f"hexagonal stack of {spec['rings']} ring{'s' if spec['rings'] > 1 else ''}"
    return f"{len(spec['centres'])} cells"


def _title(result) -> str:
    s = result.study
    if s.kind == "plate_compression":
        what = "A cell" if s.cluster is None else f"A cluster ({_cluster_label(s.cluster)}, ω = {s.omega:g})"
        return f"{what} between plates: v = {s.reduced_volume:g}, plate adhesion ω_w = {s.plate_adhesion:g}"
    what = "A doublet" if s.cluster is None else f"A {_cluster_label(s.cluster)}"
    return f"{what} pulled apart: ω = {s.omega:g}, v = {s.reduced_volume:g} ({s.branch} branch)"


def experiment_findings(result) -> list[str]:
    s, v, t = result.study, result.values, result.tables["states"]
    out = []
    unstable = int((~t["stable"]).sum()) if len(t) else 0
    out.append(f"- {len(t)} states; {unstable} unstable (index > 0)." if len(t) else "- no state was reached")
    for _, e in result.tables["events"].iterrows():
        where = e["gap"] if s.kind == "plate_compression" else e["extension"]
        what = {"bifurcation": f"a bifurcation (index {e['index_before']} → {e['index_after']} on the followed branch)", "contact_vanishes": f"the contact {e['bodies']} lets go",
                "contact_forms": f"{e['bodies']} touch", "fold": "a fold (the stable branch ends)",
                "point_releases": f"the point contact {e['bodies']} lets go"}.get(e["kind"], e["kind"])
        out.append(f"- {e['leg']}: at {'h' if s.kind == 'plate_compression' else 'd − d₀'} = {where:.7g}, {what}; the path {e['action']}.")
    for _, st in result.tables["stops"].iterrows():
        if st["reason"] != "REACHED":
            out.append(f"- the {st['leg']} leg stopped ({st['reason']}): {st['message']}")
    if s.kind == "plate_compression":
        out.append(f"- unloaded height H₀ = {number(v['unloaded_height'], 7)}, width W₀ = {number(v['unloaded_width'], 7)} (strain 1 − h/H₀; "
                   "2D stress F/W₀).")
        if v.get("tangent_modulus_at_largest_strain") is not None:
            out.append(f"- tangent modulus d(F/W₀)/dε at the largest stable strain ε = {v['largest_strain']:.4g}: "
                       f"{number(v['tangent_modulus_at_largest_strain'], 5)} κ/r³ (per strain, central differences over the visited "
                       "strains; a secant modulus from zero load is not defined where adhesion makes F < 0).")
        if len(t):
            last = t.iloc[-1]
            out.append(f"- at the smallest gap h = {last['gap']:.5g}: F = {number(last['force'], 6)}, apparent tension F h/(2B) = "
                       f"{number(last['apparent_tension'], 5)} against the Laplace value Δp h/2 = {number(last['laplace_tension'], 5)}: "
                       "the liquid-drop formula does not measure an elastic cell's tension (it is not a drop: bending carries part of "
                       "the load).")
            if s.cluster is None:
                out.append(f"- the stadium bound: a cell of perimeter 2π and reduced volume v cannot be squeezed below h = 2 − 2√(1 − v) = "
                           f"{2 - 2 * math.sqrt(1 - s.reduced_volume):.6g} (there its free arcs are half circles), so the force diverges there.")
    else:
        out.append(f"- rest separation of the held points d₀ = {number(v['rest_separation'], 8)}.")
        if v.get("first_failure") and s.cluster is not None:
            out.append(f"- the first contact to fail is {v['first_failure']}, at d − d₀ = {number(v['first_failure_extension'], 8)} "
                       f"({v['first_failure_kind']}).")
        if v.get("detachment_extension") is not None and v.get("detachment_force") is not None:
            out.append(f"- the contact lets go at d − d₀ = {number(v['detachment_extension'], 8)} with F = {number(v.get('detachment_force'), 6)}"
                       " (located: the contact length reaches zero).")
        elif v.get("detachment_extension") is not None:
            out.append(f"- the sample snaps at a fold at d − d₀ = {number(v['detachment_extension'], 8)} (its stable branch ends there) and "
                       "comes apart.")
        if v.get("snap_barrier_coefficient") is not None:
            out.append(f"- before the fold the barrier to snapping (the saddle branch past the fold minus the stable branch, "
                       f"`snap_barrier.csv`) is {number(v['snap_barrier_coefficient'], 5)} (d_f − d)^(3/2), the fold's normal form.")
        if v.get("pull_off_force") is not None:
            out.append(f"- pull-off force (the largest force on the followed path, at its points and the detachment): "
                       f"{number(v['pull_off_force'], 6)}.")
    return out


def write_experiment_report(result, tmp: Path, provenance: list[str]) -> None:
    study = result.study
    for name, frame in result.tables.items():
        frame.to_csv(tmp / f"{name}.csv", index=False)
    figures: dict[str, str] = {}
    if study.output.figures and result.frames:
        _force_figure(result, tmp / "force.png")
        figures["Force against the load (solid: stable, hollow: unstable)"] = "force.png"
        _shapes_figure(result, tmp / "shapes.png")
        figures["Shapes along the load (contacts and plate contacts in red)"] = "shapes.png"
        _animation(result, tmp / "shapes.gif")
        figures["The same, animated"] = "shapes.gif"
    if not study.output.report:
        return
    how = ("How it is computed: every state is an equilibrium of the discrete-curve model (spectral pieces, "
           f"{study.nodes_per_piece} nodes per piece) with each cell's perimeter and area fixed; the load is followed by "
           "pseudo-arclength continuation with contacts free to form and break (plate contacts included), every event located; "
           "the force is the derivative of the energy in the load (envelope theorem).  Stability: the index of each state (unstable "
           "directions of the constrained Hessian, counted in full).  Energies in κ, lengths in r = perimeter/2π.")
    if study.kind == "plate_compression":
        how += ("  Plates: y = ∓h/2, both moving with the gap.  Apparent tension: the 2D form of the Laplace relation used for "
                "aggregates between plates (Foty et al. 1996, Development 122:1611), σ_app = F R₁/B with R₁ = h/2 (a drop that does "
                "not wet the plates) and B the contact width on one plate.")
    else:
        how += ("  Pull: the middles of the two far free arcs are held on one line and moved apart (a dual pipette); the "
                f"{study.branch} branch is followed.")
    lines = [f"# {_title(result)}", "", study.description.strip(), "", how, ""]
    if study.units is not None:
        from ..units import unit_system

        si = {k: v for k, v in result.values.items() if k.endswith(("_m", "_N", "_J", "_Pa", "_per_m")) and v is not None}
        lines += ["## Physical units", "", unit_system(study.units).describe(), ""]
        lines += [f"- {k} = {v:.6g}" for k, v in si.items()] + [""]
    lines += ["## Findings", ""] + experiment_findings(result)
    cols = [c for c in ["strain", "gap", "extension", "force", "tangent_modulus", "energy", "index", "symmetry", "plate_contact", "contact_length", "dp",
                        "apparent_tension", "laplace_tension", "graph"] if c in result.tables["states"]]
    lines += ["", "## States", "", markdown_table(result.tables["states"][cols], 8) if len(result.tables["states"]) else "(none)", ""]
    if len(result.tables["events"]):
        lines += ["## Events", "", markdown_table(result.tables["events"], 8), ""]
    if figures:
        lines += ["## Figures", ""] + [f"### {t}\n\n![{t}]({f})\n" for t, f in figures.items()]
    lines += ["## Files", ""] + [f"- `{name}.csv`" for name in result.tables] + ["- `protocol.yaml`: the protocol as run", ""]
    lines += ["## Provenance", ""] + [f"- {p}" for p in provenance] + [f"- run time: {result.seconds:.1f} s", ""]
    (tmp / "README.md").write_text("\n".join(lines))
