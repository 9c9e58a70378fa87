"""Writing a run's output folder atomically: all of it, or nothing (the old folder is kept)."""

from __future__ import annotations

import shutil
import tempfile
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..run import Result, summary_over_adhesion
from ..solvers import AnalyticSolver


def _dense_summary(result: Result):
    """A dense omega sweep for the panels' lines, when the analytic cell makes it cheap."""
    if result.solver_name != "analytic":
        return None, None
    top = max(max(result.protocol.omega) * 1.1, 2.0)
    omegas = np.geomspace(1.02, top, 80)
    note = (
        f"Lines: the analytic cell on 80 values of omega from 1.02 to {top:.3g} (the dashed failure boundary of "
        "the paper's Figs. 4b/5b is its failure point at each omega); markers: the protocol's omegas."
    )
    return summary_over_adhesion(AnalyticSolver(), result.protocol.lattice, omegas), note


def _companion_lattice(result: Result, dense):
    """Fig. 5 overlays the square and hexagonal lattices: the other one, on the same omegas."""
    if dense is None or result.protocol.lattice.name == "chain":
        return None
    other = "hexagonal" if result.protocol.lattice.name == "square" else "square"
    return summary_over_adhesion(AnalyticSolver(), other, dense["omega"].to_numpy())


def _other_lattice_summary(result: Result):
    """Square vs hexagonal bulk modulus at the same omegas (the paper's claim under Fig. 5a)."""
    name = result.protocol.lattice.name
    if name == "chain" or result.protocol.reduced_volume is not None:
        return None
    other = "hexagonal" if name == "square" else "square"
    return summary_over_adhesion(AnalyticSolver(), other, result.protocol.omega)


def _shapes_table(result: Result):
    """Cell outlines as coordinates: one row per point (omega, label, R, x, y)."""
    import pandas as pd

    frames = [
        pd.DataFrame({"omega": run.scene.adhesion, "label": shape.label, "R": shape.spacing,
                      "x": shape.outline[:, 0], "y": shape.outline[:, 1]})
        for run in result.runs for shape in run.shapes
    ]
    return pd.concat(frames, ignore_index=True) if frames else pd.DataFrame(columns=["omega", "label", "R", "x", "y"])


def check_output_folder(out_dir: Path | str) -> Path:
    """Refuse an output folder that would lose data: a file, or a folder that is not a virtlab report.

    A report folder (one holding ``protocol.yaml``) or an empty folder may be replaced.
    """
    out_dir = Path(out_dir)
    if out_dir.exists() and not out_dir.is_dir():
        raise InputError("--out", f"{out_dir} is a file; give a folder for the report")
    if out_dir.is_dir() and any(out_dir.iterdir()) and not (out_dir / "protocol.yaml").is_file():
        raise InputError("--out", f"{out_dir} exists and is not a virtlab report folder; give a new or empty folder")
    try:
        out_dir.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError("--out", f"cannot create {out_dir.parent} ({exc.strerror or exc.__class__.__name__})") from None
    return out_dir


def provenance(kind: str, extra: list[str] | None = None) -> list[str]:
    """Who made a report: virtlab's version and git commit (when run from a repository), the date, what was run."""
    import datetime
    import subprocess

    from .. import __version__

    commit = "not a git checkout"
    try:
        root = Path(__file__).resolve().parents[2]
        out = subprocess.run(["git", "-C", str(root), "rev-parse", "--short=12", "HEAD"], capture_output=True, text=True, timeout=5)
        if out.returncode == 0:
            commit = out.stdout.strip()
            dirty = subprocess.run(["git", "-C", str(root), "status", "--porcelain", "--untracked-files=no"], capture_output=True, text=True, timeout=5)
            if dirty.returncode == 0 and dirty.stdout.strip():
                commit += " (with uncommitted changes)"
    except (OSError, subprocess.SubprocessError):
        pass
    date = datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    return [f"virtlab {__version__}, commit {commit}", f"made {date}", f"run: {kind}"] + list(extra or [])


def write_report(result, out_dir: Path | str) -> Path:
    """Write a run's report folder: a protocol run (curve.csv, summary.csv, events.csv, report.md, figures) or a
    phase study (its tables, figures, README.md), with protocol.yaml.

    Everything is first written to a temporary sibling folder and then moved into place, so an
    interrupted or failing write leaves the previous report untouched.
    """
    out_dir = check_output_folder(out_dir)
    try:
        tmp = Path(tempfile.mkdtemp(prefix=f".tmp-{out_dir.name}-", dir=out_dir.parent))
    except OSError as exc:
        raise InputError("--out", f"cannot write in {out_dir.parent} ({exc.strerror or exc.__class__.__name__})") from None
    try:
        if isinstance(result, Result):
            _fill_protocol_report(result, tmp)
        else:
            from ._phases import write_phase_report

            (tmp / "protocol.yaml").write_text(result.study.to_yaml())
            write_phase_report(result, tmp, provenance(result.study.kind, [f"nodes per piece: {', '.join(str(n) for n in result.study.resolutions)}"]))
        if out_dir.exists():
            old = out_dir.with_name(f".old-{out_dir.name}")
            if old.exists():
                shutil.rmtree(old)
            out_dir.rename(old)
            tmp.rename(out_dir)
            shutil.rmtree(old)
        else:
            tmp.rename(out_dir)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return out_dir


def _fill_protocol_report(result: Result, tmp: Path) -> None:
    from . import _figures, _markdown  # matplotlib only when a report is written

    opts = result.protocol.output
    (tmp / "protocol.yaml").write_text(result.protocol.to_yaml())
    if opts.curve:
        result.curve.to_csv(tmp / "curve.csv", index=False)
    if opts.summary:
        result.summary.to_csv(tmp / "summary.csv", index=False)
        result.events.to_csv(tmp / "events.csv", index=False)
    if opts.shapes:
        _shapes_table(result).to_csv(tmp / "shapes.csv", index=False)
    figures: dict[str, str] = {}
    dense, note = (None, None)
    if opts.figures:
        dense, note = _dense_summary(result)
        curve_name = "force_strain.png" if result.protocol.response == "force" else "pressure_area_strain.png"
        _figures.load_curve(result, dense, tmp / curve_name)
        figures["Load curve, failure points marked x"] = curve_name
        if len(result.protocol.omega) > 1 or dense is not None:
            panels = "fig4_panels.png" if result.protocol.response == "force" else "fig5_panels.png"
            companion = _companion_lattice(result, dense)
            _figures.paper_panels(result, dense, tmp / panels, companion)
            figures["The paper's Fig. 4 panels" if panels.startswith("fig4") else "The paper's Fig. 5 panels"] = panels
        if result.protocol.reduced_volume is not None:
            _figures.pressure_difference(result, tmp / "pressure_difference.png")
            figures["Pressure difference along the load"] = "pressure_difference.png"
        if opts.shapes:
            _figures.shapes(result, tmp / "shapes.png")
            figures["Cell shapes (neighbours in grey)"] = "shapes.png"
    if opts.report:
        (tmp / "report.md").write_text(_markdown.render(result, figures, note, _other_lattice_summary(result)))
