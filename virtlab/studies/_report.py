"""The study report: markdown and figures drawn from the results table alone.

``write_study_report(DIR)`` reads the store (``study.sqlite``) and rewrites the tables,
``report.md`` and ``figures/*.png``; nothing is rerun, so a report can be regenerated at any
time (``virtlab study-report DIR``).  Into the sweep's own folder it writes under the
folder's lock, file by file (each atomically); into another folder (``--out``) it builds the
whole folder and swaps it in (:func:`virtlab.outputs.building`).
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pandas as pd

from ..outputs import building, check_output_folder, replace_file
from ._sweep import export_tables
from ._store import StoreLock, StudyStore, check_store, param_column

QUANTITIES = {
    "youngs_modulus": "Young's modulus $Y = K R_0/H_0$ (Eq. 33)",
    "bulk_modulus": "bulk modulus $K_A$ (Eqs. 39, 43)",
    "stiffness": "stiffness $K = d^2E/dR^2$ (Eq. 32)",
    "failure_strain": r"failure strain $\xi_m$",
    "failure_area_strain": r"failure area strain $\sigma_m$",
    "failure_force": "pull-off force $F_m$",
    "failure_pressure": "failure pressure $P_m$",
}
_DPI = 110


def _figure_object(**kwargs):
    """A matplotlib ``Figure`` (no pyplot, no global backend; matplotlib is imported only when drawing)."""
    from matplotlib.figure import Figure

    return Figure(**kwargs)


def _viridis():
    import matplotlib

    return matplotlib.colormaps["viridis"]


def _numeric(column: pd.Series) -> tuple[pd.Series, str] | None:
    """A parameter column as numbers, and the unit of the axis: plain numbers, or quantities
    written with units (``'1e-8 J/m^2'``, e.g. a varied ``units.adhesion_energy``), in SI."""
    values = pd.to_numeric(column, errors="coerce")
    if values.notna().all():
        return values, ""
    from ..units import UNITS

    try:
        quantities = [UNITS.Quantity(str(v)).to_base_units() for v in column]
    except Exception:  # not quantities: a categorical parameter, no x axis
        return None
    units = {str(q.units) for q in quantities}
    if len(units) != 1:
        return None
    return pd.Series([float(q.magnitude) for q in quantities], index=column.index), f" [{quantities[0].units:~P}]"


def _x_axes(results: pd.DataFrame, dimensions: list[str]) -> list[str]:
    """Numeric varied parameters with more than one value: the x axes of the figures."""
    axes = []
    for name in dimensions:
        numeric = _numeric(results[param_column(name)])
        if numeric is not None and numeric[0].nunique() > 1:
            axes.append(name)
    return axes


def _figure(done: pd.DataFrame, x_name: str, dimensions: list[str], path: Path) -> list[str]:
    """One panel per quantity against one parameter; one line per combination of the others."""
    x_col = param_column(x_name)
    numeric, x_unit = _numeric(done[x_col])
    done = done.assign(**{x_col: numeric})
    present = [q for q in QUANTITIES if q in done and done[q].notna().any()]
    if not present:
        return []
    others = [param_column(d) for d in dimensions if d != x_name] + ["lattice"]
    others = [c for c in others if c in done and done[c].nunique() > 1]
    groups = list(done.groupby(others, sort=False, dropna=False)) if others else [((), done)]
    ncols = min(3, len(present))
    nrows = int(np.ceil(len(present) / ncols))
    fig = _figure_object(figsize=(4.2 * ncols, 3.4 * nrows))
    axes = fig.subplots(nrows, ncols, squeeze=False)
    colours = _viridis()(np.linspace(0.0, 0.9, max(len(groups), 1)))
    x_all = pd.to_numeric(done[x_col]).to_numpy(dtype=float)
    logx = bool(np.all(x_all > 0) and x_all.max() / x_all.min() > 20)
    for ax, quantity in zip(axes.flat, present):
        for colour, (label, rows) in zip(colours, groups):
            rows = rows.sort_values(x_col)
            y = rows[quantity].to_numpy(dtype=float, na_value=np.nan)
            if np.all(np.isnan(y)):
                continue
            label = label if isinstance(label, tuple) else (label,)
            text = ", ".join(_label(c, v) for c, v in zip(others, label)) or None
            ax.plot(pd.to_numeric(rows[x_col]), y, "o-", ms=3, lw=1.2, color=colour, label=text)
        ax.set_xlabel(x_name + x_unit)
        ax.set_title(QUANTITIES[quantity], fontsize=9)
        if logx:
            ax.set_xscale("log")
        values = done[quantity].dropna().to_numpy(dtype=float)
        if values.size and np.all(values > 0) and values.max() / values.min() > 100:
            ax.set_yscale("log")
        ax.grid(alpha=0.3)
    for ax in list(axes.flat)[len(present):]:
        ax.set_visible(False)
    handles, labels = {}, []
    for ax in axes.flat:
        for handle, text in zip(*ax.get_legend_handles_labels()):
            handles.setdefault(text, handle)
    if 1 < len(handles) <= 12:
        fig.legend(list(handles.values()), list(handles), loc="lower center", ncol=min(3, len(handles)), fontsize=8)
        fig.tight_layout(rect=(0, 0.04 * int(np.ceil(len(handles) / 3)), 1, 1))
    else:
        fig.tight_layout()
    path.parent.mkdir(exist_ok=True)
    with replace_file(path) as tmp:
        fig.savefig(tmp, dpi=_DPI, format="png")
    return present


def _label(column: str, value) -> str:
    name = column.removeprefix("param_")
    if name == "protocol_file":
        return Path(str(value)).stem
    return f"{name}={value}"


def _markdown_table(frame: pd.DataFrame, max_rows: int = 20) -> str:
    frame = frame.head(max_rows)
    if frame.empty:
        return "(none)\n"
    def cell(v):
        if v is None or v is pd.NA or (isinstance(v, float) and np.isnan(v)):
            return ""
        return f"{v:.6g}" if isinstance(v, float) else str(v).replace("|", "\\|")
    lines = ["| " + " | ".join(frame.columns) + " |", "|" + "---|" * len(frame.columns)]
    lines += ["| " + " | ".join(cell(v) for v in row) + " |" for row in frame.itertuples(index=False)]
    return "\n".join(lines) + "\n"


def write_study_report(store_or_dir: str | Path, out_dir: str | Path | None = None) -> Path:
    """Regenerate a study's tables, ``report.md`` and ``figures/`` from its store (nothing is rerun).

    Parameters
    ----------
    store_or_dir : path
        The study folder or its ``study.sqlite``.
    out_dir : path, optional
        Where to write (default: the folder of the store, which must be the sweep's own,
        and is locked while writing).  Another folder is built whole and swapped in; it must
        be new, empty or made by ``study-report`` before.

    Returns
    -------
    Path
        The markdown file.

    Raises
    ------
    InputError
        no store, an empty or damaged store, a folder virtlab may not write, a folder in use.
    """
    field = str(store_or_dir)
    path = check_store(store_or_dir, field)
    if out_dir is None or os.path.realpath(out_dir) == os.path.realpath(path.parent):
        folder = check_output_folder(path.parent, "sweep")
        with StoreLock(folder, "study-report", field=field), StudyStore(path) as store:
            return export_study(store, folder)
    out = check_output_folder(out_dir, "study-report")
    with StoreLock(path.parent, "study-report", field=field), StudyStore(path, readonly=True) as store, \
            building(out, "study-report") as tmp:
        export_tables(store, tmp)
        _write_report(store, tmp, shown=out)
    return out / "report.md"


def export_study(store: StudyStore, out_dir: str | Path) -> Path:
    """Write the tables (:func:`export_tables`) and the report into a study's folder; return the report."""
    export_tables(store, out_dir)
    return _write_report(store, Path(out_dir), shown=Path(out_dir))


def _write_report(store: StudyStore, out_dir: Path, *, shown: Path) -> Path:
    """``report.md`` and ``figures/`` in ``out_dir``; ``shown`` is the folder named in the text."""
    results = store.results()
    points = store.points()
    dimensions = store.dimensions()
    name = store.meta("name", store.path.parent.name)
    description = store.meta("description", "")
    done = results[results["status"] == "done"]
    counts = points["status"].value_counts()
    lines = [f"# Study {name}", ""]
    if description:
        lines += [description.strip(), ""]
    lines += [
        f"{len(points)} points: {counts.get('done', 0)} done, {counts.get('failed', 0)} failed, "
        f"{counts.get('pending', 0)} pending. Parameters varied: {', '.join(dimensions) or '(none)'}.",
        "",
        "Every number and figure below is drawn from `results.parquet` (the store's results table); "
        "regenerate with `virtlab study-report " + str(shown) + "` without rerunning any point.",
        "",
    ]
    if "youngs_modulus_Pa" in results or "youngs_modulus_N_per_m" in results or "bulk_modulus_Pa" in results:
        lines += ["The protocol has physical units: SI columns (unit in the name) are in the results table.", ""]
    for x_name in _x_axes(done, dimensions) if len(done) else []:
        figure = out_dir / "figures" / f"vs_{x_name.replace('.', '_')}.png"
        shown = _figure(done, x_name, dimensions, figure)
        if shown:
            lines += [f"## Against {x_name}", "", f"![moduli and failure against {x_name}](figures/{figure.name})", ""]
    failed = points[points["status"] == "failed"]
    if len(failed):
        lines += ["## Failed points", "", _markdown_table(failed[[c for c in failed.columns if c.startswith("param_")] + ["error"]]), ""]
    columns = ["point", *(param_column(d) for d in dimensions), "lattice", "omega",
               *(q for q in QUANTITIES if q in done and done[q].notna().any())]
    columns = list(dict.fromkeys(c for c in columns if c in done))
    lines += ["## Results (first 20 rows)", "", _markdown_table(done[columns]), ""]
    report = out_dir / "report.md"
    with replace_file(report) as tmp:
        tmp.write_text("\n".join(lines))
    return report
