"""Virtual experiments against measured data: the units block, SI results, and fits of SYNTHETIC data made by the
independent shooting reference (``tests/references/make_experiment_data.py``, no virtlab code).

The data files in ``studies/`` state their truth (omega, k_b) and noise in their header; the tests check that their
rows are the reference's forces plus the stated noise, and that the fit recovers the truth within twice its stated
one-sigma uncertainty.  The SI scales are written out by hand: in the slab form a force unit is k_b d / R_cell^2
(virtlab/units.py) = 2e-19 J x 5e-6 m / (1e-5 m)^2 = 1e-14 N, a length unit R_cell = 1e-5 m.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from tests.references import cluster_reference as ref
from tests.references import make_experiment_data as synthetic
from virtlab import load_protocol, run
from virtlab.errors import FitError, InputError
from virtlab.studies import fit_measurements, load_protocol_with_units, read_measurements, vocabulary_of
from virtlab.units import unit_system

REPO = Path(__file__).resolve().parents[1]
DOUBLET_FIT = REPO / "studies" / "doublet_separation_fit.yaml"
DOUBLET_DATA = REPO / "studies" / "doublet_separation_data.csv"
PLATE_FIT = REPO / "studies" / "plate_compression_fit.yaml"
PLATE_DATA = REPO / "studies" / "plate_compression_data.csv"
FORCE_UNIT = 2e-19 * 5e-6 / 1e-5**2  # N: k_b d / R_cell^2 of the protocol files, by hand
ENV = {**os.environ, "PYTHONPATH": str(REPO)}


def _measured(path: Path) -> pd.DataFrame:
    return pd.read_csv(path, comment="#")


# -- the units block ----------------------------------------------------------------------------
def test_an_experiment_with_units_reports_forces_in_newton_and_lengths_in_metre():
    study = load_protocol({**_yaml(DOUBLET_FIT), "extension": [0.05, 0.1], "output": {"figures": False, "report": False}})
    result = run(study)
    states = result.tables["states"]
    assert np.allclose(states["force_N"].astype(float), states["force"] * FORCE_UNIT, rtol=1e-12)
    assert np.allclose(states["extension_m"].astype(float), states["extension"] * 1e-5, rtol=1e-12)
    assert result.values["pull_off_force_N"] == pytest.approx(result.values["pull_off_force"] * FORCE_UNIT, rel=1e-12)


def _yaml(path: Path) -> dict:
    import yaml

    return yaml.safe_load(path.read_text())


@pytest.mark.parametrize("change, field", [
    ({"units": 3}, "units"),
    ({"units": {"cell_radius": "10 um", "bending_rigidity": "2 m"}}, "units.bending_rigidity"),
    ({"units": {"cell_radius": "10 um", "bending_rigidity": "2e-19 J"}}, "units.slab_depth"),
    ({"units": {"cell_radius": "10 um", "bending_rigidity": "2e-19 J", "slab_depth": "5 um", "adhesion_energy": "1e-8 J/m^2"}},
     "units.adhesion_energy"),  # one cell between plates: no cell-cell adhesion to give
])
def test_a_bad_units_block_of_a_plate_compression_names_its_field(change, field):
    with pytest.raises(InputError) as err:
        load_protocol({**_yaml(PLATE_FIT), **change})
    assert err.value.field == field


def test_a_doublets_omega_may_come_from_its_adhesion_energy():
    # W R_cell^2 / k_b = 6e-9 J/m^2 x (1e-5 m)^2 / 2e-19 J = 3
    data = _yaml(DOUBLET_FIT)
    del data["omega"]
    data["units"]["adhesion_energy"] = "6e-9 J/m^2"
    assert load_protocol(data).omega == pytest.approx(3.0)


# -- the synthetic data are the shooting reference plus the stated noise -------------------------
def test_synthetic_doublet_rows_are_the_shooting_reference_plus_the_stated_noise():
    spec = synthetic.DOUBLET
    rows = _measured(DOUBLET_DATA)
    assert DOUBLET_DATA.read_text().startswith("# SYNTHETIC DATA - NOT A MEASUREMENT")
    unit = synthetic.force_unit(spec["ratio"]) * 1e15  # fN
    sigma = rows["force_error [fN]"].iloc[0] / unit
    noise = synthetic.unit_noise(spec["seed"], len(rows)) * sigma
    d0 = ref.doublet(spec["omega"], spec["v"]).length
    for i in (0, 2):  # near the start (cheap continuations of the reference)
        extension = rows["extension [um]"].iloc[i] / 10.0
        want = ref.pulled_doublet(spec["omega"], spec["v"], d0 + extension).force
        assert rows["force [fN]"].iloc[i] / unit - noise[i] == pytest.approx(want, rel=1e-7)


def test_synthetic_plate_row_is_the_shooting_reference_plus_the_stated_noise():
    spec = synthetic.PLATE
    rows = _measured(PLATE_DATA)
    assert PLATE_DATA.read_text().startswith("# SYNTHETIC DATA - NOT A MEASUREMENT")
    unit = synthetic.force_unit(spec["ratio"]) * 1e15
    noise = synthetic.unit_noise(spec["seed"], len(rows)) * rows["force_error [fN]"].to_numpy() / unit
    gap = rows["gap [um]"].iloc[-1] / 10.0
    want = ref.plate_cell(gap, spec["v"], spec["omega_w"]).force
    assert rows["force [fN]"].iloc[-1] / unit - noise[-1] == pytest.approx(want, rel=1e-6)


# -- the fits recover the truth ------------------------------------------------------------------
def test_doublet_fit_recovers_omega_and_rigidity_within_twice_their_uncertainty(tmp_path):
    out = tmp_path / "cmp"
    done = subprocess.run([sys.executable, "-m", "virtlab", "compare", str(DOUBLET_FIT), str(DOUBLET_DATA), "--out", str(out),
                           "--quiet"], env=ENV, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    params = pd.read_csv(out / "fit_parameters.csv").set_index("parameter")
    truth = {"omega": synthetic.DOUBLET["omega"], "bending_rigidity": synthetic.DOUBLET["ratio"] * 2e-19,
             "adhesion_energy": synthetic.DOUBLET["omega"] * synthetic.DOUBLET["ratio"] * 2e-19 / 1e-5**2}
    for name, value in truth.items():
        fitted, sigma = params.loc[name, "value"], params.loc[name, "uncertainty"]
        assert 0 < sigma < 0.1 * abs(value)
        assert abs(fitted - value) < 2 * sigma, (name, fitted, sigma, value)
    report = (out / "report.md").read_text()
    assert "SYNTHETIC DATA" in report and "overlay.png" in report
    comparison = pd.read_csv(out / "comparison.csv")
    assert "extension" in comparison and (comparison["unit"] == "N").all()


def test_a_pulled_two_cell_chain_is_the_doublet_and_its_fit_recovers_the_truth(tmp_path):
    """``cluster_pull`` of a chain of two cells is the doublet separation: fitted to the same SYNTHETIC doublet data (the
    shooting reference), it recovers omega and the rigidity within twice their uncertainty."""
    import yaml

    spec = {**_yaml(DOUBLET_FIT), "protocol": "cluster_pull", "cluster": {"shape": "chain", "cells": 2}}
    path = tmp_path / "pull.yaml"
    path.write_text(yaml.safe_dump(spec))
    study = load_protocol_with_units(path)
    assert study.kind == "cluster_pull"
    fit = fit_measurements(study, read_measurements(DOUBLET_DATA, unit_system(study.units), vocabulary_of(study)))
    params = fit.parameters.set_index("parameter")
    truth = {"omega": synthetic.DOUBLET["omega"], "bending_rigidity": synthetic.DOUBLET["ratio"] * 2e-19}
    for name, value in truth.items():
        fitted, sigma = params.loc[name, "value"], params.loc[name, "uncertainty"]
        assert 0 < sigma < 0.1 * abs(value)
        assert abs(fitted - value) < 2 * sigma, (name, fitted, sigma, value)
    assert fit.model.startswith("cluster_pull: the cells of a chain of 2")


def test_plate_fit_recovers_the_rigidity_within_twice_its_uncertainty():
    study = load_protocol_with_units(PLATE_FIT)
    data = read_measurements(PLATE_DATA, unit_system(study.units), vocabulary_of(study))
    fit = fit_measurements(study, data)
    rigidity, sigma = fit.value("bending_rigidity")
    truth = synthetic.PLATE["ratio"] * 2e-19
    assert 0 < sigma < 0.05 * truth
    assert abs(rigidity - truth) < 2 * sigma
    assert "omega" not in set(fit.parameters["parameter"])  # one cell: omega is not a parameter of the plates
    adhesion, d_adhesion = fit.value("plate_adhesion_energy")
    assert adhesion == pytest.approx(0.1 * rigidity / 1e-5**2)  # omega_w k_b / R_cell^2
    assert d_adhesion == pytest.approx(0.1 * sigma / 1e-5**2)


# -- refused input and refused fits --------------------------------------------------------------
def test_a_bad_column_is_one_line_naming_it_exit_2_and_nothing_written(tmp_path):
    data = tmp_path / "pull.csv"
    data.write_text("extension [um],colour\n1.0,red\n2.0,blue\n")
    out = tmp_path / "cmp"
    done = subprocess.run([sys.executable, "-m", "virtlab", "compare", str(DOUBLET_FIT), str(data), "--out", str(out)],
                          env=ENV, capture_output=True, text=True, timeout=120)
    assert done.returncode == 2
    lines = done.stderr.splitlines()
    assert len(lines) == 1 and "Traceback" not in done.stderr
    assert "pull.csv: colour" in lines[0] and "allowed:" in lines[0] and "extension" in lines[0]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["pull.csv"]


@pytest.mark.parametrize("text, field, words", [
    ("extension [fN],force [fN]\n1,1\n2,2\n", "d.csv: extension [fN]", "not a unit of m"),
    ("extension [um],force [um]\n1,1\n2,2\n", "d.csv: force [um]", "not a unit of N"),
    ("strain,force [fN]\n0.1,1\n0.2,2\n", "d.csv: strain", "unknown column"),
    ("gap [um],force [fN]\n13.8,1\n13.7,2\n", "d.csv: gap [um]", "unknown column"),  # a plate's load, not a pull's
    ("extension [um],force [fN],pull_off_force [fN]\n1,1,3\n2,2,3\n", "d.csv", "one load column \\(extension\\)"),
])
def test_data_of_the_wrong_kind_for_a_doublet_name_the_column(tmp_path, text, field, words):
    path = tmp_path / "d.csv"
    path.write_text(text)
    study = load_protocol_with_units(DOUBLET_FIT)
    with pytest.raises(InputError, match=words) as err:
        read_measurements(path, unit_system(study.units), vocabulary_of(study))
    assert err.value.field == field


def test_an_extension_beyond_the_model_is_refused_naming_the_column(tmp_path):
    path = tmp_path / "d.csv"
    path.write_text("extension [um],force [fN]\n-1,1\n2,2\n")
    study = load_protocol_with_units(DOUBLET_FIT)
    data = read_measurements(path, unit_system(study.units), vocabulary_of(study))
    with pytest.raises(InputError, match="-0.1 cell radii") as err:
        fit_measurements(study, data)
    assert err.value.field == "d.csv: extension"


def test_a_gap_below_the_stadium_bound_is_refused_naming_the_column(tmp_path):
    # a cell of perimeter 2 pi and area pi v fits between plates only for gap > 2 - 2 sqrt(1 - v) = 1.3675 (v = 0.9)
    path = tmp_path / "d.csv"
    path.write_text("gap [um],force [fN]\n13.8,1\n13.6,2\n")
    study = load_protocol_with_units(PLATE_FIT)
    data = read_measurements(path, unit_system(study.units), vocabulary_of(study))
    with pytest.raises(InputError, match="1.36 cell radii") as err:
        fit_measurements(study, data)
    assert err.value.field == "d.csv: gap"


def test_a_doublet_fit_the_data_do_not_determine_is_refused(tmp_path):
    # one extension measured twice: any omega fits it exactly with its own rigidity
    path = tmp_path / "d.csv"
    path.write_text("extension [um],force [fN]\n5,40\n5,40\n")
    study = load_protocol_with_units(DOUBLET_FIT)
    data = read_measurements(path, unit_system(study.units), vocabulary_of(study))
    with pytest.raises(FitError, match="do not determine"):
        fit_measurements(study, data)


# -- the table of published values -----------------------------------------------------------------
def test_published_values_are_cited_converted_to_si_and_say_2d_or_3d():
    from virtlab.units import UNITS

    path = REPO / "data" / "published" / "cell_aggregate_mechanics.csv"
    header = "\n".join(line for line in path.read_text().splitlines() if line.startswith("#"))
    table = pd.read_csv(path, comment="#", keep_default_na=False)
    assert len(table) > 0
    for _, row in table.iterrows():
        assert f"#   {row['source_id']} " in header  # every row's source is cited in full in the header
        assert row["dimension"] in ("2D", "3D") and row["method"] and row["where_stated"]
        if row["unit"]:
            assert float(row["value_si"]) == pytest.approx(UNITS.Quantity(float(row["value"]), row["unit"]).to(row["unit_si"]).magnitude)
        else:
            assert float(row["value_si"]) == float(row["value"]) and row["unit_si"] == ""
    assert "Not verified (source text not reachable" in header


def test_a_tabulated_doublet_is_predicted_by_its_located_detachment_and_largest_force():
    # the table model (pull-off force and detachment extension per sample) at omega = 3 on the symmetric branch against
    # the shooting reference: the detachment is located (an event of the path), the pull-off force is the vertex of the
    # parabola through the largest force of the run (extensions 0.1 r apart) and its neighbours; the reference's maximum
    # is a golden-section search on its own continuation.  The force curve is sharply curved there (F'' ~ -40), so the
    # largest point alone would be 0.5 % low; the vertex is asserted to 0.3 % of the reference's maximum
    from virtlab.studies import Observation, experiment_model  # the table model's prediction alone, with no fit around it

    study = load_protocol_with_units(DOUBLET_FIT)
    path = REPO / "studies" / "doublet_separation_data.csv"
    data = read_measurements(path, unit_system(study.units), vocabulary_of(study))
    model = experiment_model(study, data, unit_system(study.units))
    obs = [Observation("detachment_extension", None, 1.0, None), Observation("pull_off_force", None, 1.0, None)]
    detachment, pull_off = model.dimensionless(3.0, obs)
    want = ref.pulled_doublet_detachment(3.0, 0.9)
    assert detachment == pytest.approx(want.d - ref.doublet(3.0, 0.9).length, abs=2e-3)
    peak = ref.pulled_doublet_peak_force(3.0, 0.9).force
    assert pull_off == pytest.approx(peak, rel=3e-3)
