"""Comparison with measured data: the fit recovers known parameters from noisy synthetic data."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from virtlab.cli import main
from virtlab.errors import InputError
from virtlab.protocols import Protocol
from virtlab.studies import fit_measurements, load_protocol_with_units, read_measurements, synthesize_curve
from virtlab.units import unit_system

REPO = Path(__file__).resolve().parents[1]
EXAMPLE_PROTOCOL = REPO / "studies" / "tissue_chain.yaml"
EXAMPLE_DATA = REPO / "studies" / "tissue_chain_data.csv"
SLAB = {"cell_radius": "10 um", "bending_rigidity": "2e-19 J", "slab_depth": "5 um"}
NOMINAL_RIGIDITY = 2e-19  # J


def _protocol(kind="uniaxial_pull", lattice="chain", measure="strain", units=None) -> Protocol:
    return Protocol.from_dict({
        "protocol": kind, "lattice": lattice, "omega": 3.0, "solver": "analytic",
        "load": {"measure": measure, "start": -0.02, "stop": "failure", "points": 10},
        "units": units or SLAB,
    })


def _fit_synthetic(tmp_path, protocol, strains, omega, ratio, seed, noise=0.02, drop_errors=False):
    frame = synthesize_curve(protocol, omega, strains, noise, rigidity_ratio=ratio, seed=seed, unit="fN" if protocol.response == "force" else None)
    if drop_errors:
        frame = frame[[c for c in frame.columns if "_error" not in c]]
    path = tmp_path / f"data_{seed}.csv"
    frame.to_csv(path, index=False)
    return fit_measurements(protocol, read_measurements(path, unit_system(protocol.units)))


def test_fit_recovers_omega_and_rigidity_within_reported_uncertainty(tmp_path):
    protocol = _protocol()
    true_omega, true_rigidity = 6.0, 1.2 * NOMINAL_RIGIDITY
    pulls = []
    for seed in range(12):
        fit = _fit_synthetic(tmp_path, protocol, np.linspace(-0.05, 1.8, 20), 6.0, 1.2, seed)
        omega, d_omega = fit.value("omega")
        rigidity, d_rigidity = fit.value("bending_rigidity")
        pulls += [(omega - true_omega) / d_omega, (rigidity - true_rigidity) / d_rigidity]
    pulls = np.asarray(pulls)
    assert np.all(np.abs(pulls) < 3.5)
    assert np.mean(np.abs(pulls) < 1.0) >= 0.45  # about 68 % for calibrated one-sigma errors
    assert 0.5 < np.std(pulls) < 1.6


def test_fit_without_errors_estimates_them_from_the_scatter(tmp_path):
    fit = _fit_synthetic(tmp_path, _protocol(), np.linspace(-0.05, 1.2, 25), 4.0, 0.9, seed=7, drop_errors=True)
    omega, d_omega = fit.value("omega")
    assert abs(omega - 4.0) < 3.5 * d_omega
    assert any("estimated from the scatter" in note for note in fit.notes)


def test_square_lattice_pressure_in_pascal_is_fitted(tmp_path):
    protocol = _protocol("biaxial_pressure", "square", "area_strain")
    fit = _fit_synthetic(tmp_path, protocol, np.linspace(-0.02, 0.2, 20), 10.0, 1.5, seed=3)
    omega, d_omega = fit.value("omega")
    rigidity, d_rigidity = fit.value("bending_rigidity")
    assert abs(omega - 10.0) < 3.5 * d_omega
    assert abs(rigidity - 1.5 * NOMINAL_RIGIDITY) < 3.5 * d_rigidity
    adhesion, _ = fit.value("adhesion_energy")
    assert adhesion == pytest.approx(omega * rigidity / (1e-5) ** 2)  # W = omega k_b / R^2


def test_tabulated_modulus_and_failure_strain_give_omega_exactly(tmp_path):
    # Young's modulus and failure strain of the chain at omega = 5, k_b = 3e-19 J (pressure scale k_b/R^3 = 3e-4 Pa)
    from virtlab.run import summary_over_adhesion
    from virtlab.solvers import AnalyticSolver

    row = summary_over_adhesion(AnalyticSolver(), "chain", [5.0]).iloc[0]
    path = tmp_path / "tissues.csv"
    pd.DataFrame({
        "sample": ["liver"],
        "youngs_modulus [mPa]": [float(row["youngs_modulus"]) * 3e-4 * 1e3],
        "youngs_modulus_error [mPa]": [0.01 * float(row["youngs_modulus"]) * 3e-1],
        "failure_strain": [float(row["failure_strain"])],
        "failure_strain_error": [0.01 * float(row["failure_strain"])],
    }).to_csv(path, index=False)
    protocol = _protocol()
    fit = fit_measurements(protocol, read_measurements(path, unit_system(protocol.units)))
    assert fit.value("omega")[0] == pytest.approx(5.0, rel=1e-6)
    assert fit.value("bending_rigidity")[0] == pytest.approx(3e-19, rel=1e-6)
    assert fit.value("omega")[1] > 0


@pytest.mark.parametrize(
    "header, field",
    [
        ("strain,pressure [Pa]", "data.csv: pressure [Pa]"),  # the chain: but first the unit check
        ("strain,force [Pa]", "data.csv: force [Pa]"),
        ("strain,colour", "data.csv: colour"),
        ("strain [mm],force [nN]", "data.csv: strain [mm]"),
    ],
)
def test_bad_data_file_names_the_column(tmp_path, header, field):
    path = tmp_path / "data.csv"
    path.write_text(f"{header}\n0.1,1\n0.2,2\n")
    line_form = {"cell_radius": "10 um", "bending_rigidity": "1e-24 J*m"}
    with pytest.raises(InputError) as err:
        read_measurements(path, unit_system(line_form))
    assert err.value.field == field


def test_curve_of_the_wrong_loading_is_refused(tmp_path):
    path = tmp_path / "data.csv"
    path.write_text("area_strain,pressure [Pa]\n0.01,1\n0.02,2\n")
    protocol = _protocol()
    with pytest.raises(InputError, match="loaded by force against strain"):
        fit_measurements(protocol, read_measurements(path, unit_system(protocol.units)))


def test_example_data_file_says_it_is_synthetic_and_is_fitted_by_the_cli(tmp_path, capsys):
    header = [line for line in EXAMPLE_DATA.read_text().splitlines() if line.startswith("#")]
    assert header[0].startswith("# SYNTHETIC DATA - NOT A MEASUREMENT")
    out = tmp_path / "cmp"
    assert main(["compare", str(EXAMPLE_PROTOCOL), str(EXAMPLE_DATA), "--out", str(out), "--quiet"]) == 0
    params = pd.read_csv(out / "fit_parameters.csv")
    omega = params[(params["sample"] == "tissue_A") & (params["parameter"] == "omega")].iloc[0]
    assert abs(omega["value"] - 4.0) < 3.5 * omega["uncertainty"]  # the header's stated truth
    text = (out / "report.md").read_text()
    assert "SYNTHETIC DATA" in text and "overlay.png" in text
    for name in ("overlay.png", "residuals.png", "comparison.csv"):
        assert (out / name).stat().st_size > 0


def test_compare_without_units_is_an_input_error(tmp_path, capsys):
    assert main(["compare", str(REPO / "protocols" / "bead_tension.yaml"), str(EXAMPLE_DATA), "--out", str(tmp_path)]) == 2
    assert "units" in capsys.readouterr().err


def test_protocol_omega_may_come_from_adhesion_energy():
    protocol = load_protocol_with_units(EXAMPLE_PROTOCOL)
    assert protocol.omega == pytest.approx((5.0,))


@pytest.mark.parametrize(
    "rows, reason",
    [
        ("0.0,0\n0.1,0\n0.2,0\n0.3,0\n", "every measured force is zero"),  # was: omega = 1.0000034, rigidity 4e-114 J, exit 0
        ("0.0,0\n0.1,-1\n0.2,-2\n0.3,-3\n0.4,-4\n", "rigidity <= 0"),  # the model pulls back; these push
        ("0.1,1\n0.1,1\n", "do not determine"),  # one strain twice: omega and the rigidity trade off exactly
    ],
)
def test_a_fit_the_data_do_not_determine_is_refused_not_reported(tmp_path, rows, reason):
    from virtlab.errors import FitError

    path = tmp_path / "data.csv"
    path.write_text("strain,force [nN]\n" + rows)
    protocol = _protocol()
    with pytest.raises(FitError, match=reason):
        fit_measurements(protocol, read_measurements(path, unit_system(protocol.units)))


def test_a_refused_fit_is_exit_1_and_writes_nothing(tmp_path, capsys):
    path = tmp_path / "data.csv"
    path.write_text("strain,force [nN]\n0.0,0\n0.1,0\n0.2,0\n")
    out = tmp_path / "cmp"
    assert main(["compare", str(EXAMPLE_PROTOCOL), str(path), "--out", str(out), "--quiet"]) == 1
    err = capsys.readouterr().err
    assert err.startswith("virtlab: fit failed: sample sample: every measured force is zero") and err.count("\n") == 1
    assert sorted(p.name for p in tmp_path.iterdir()) == ["data.csv"]


def test_a_negative_measured_modulus_is_an_input_error(tmp_path):
    path = tmp_path / "data.csv"
    path.write_text("youngs_modulus [Pa],failure_strain\n-5,0.5\n")
    with pytest.raises(InputError, match="-5 is not > 0") as err:
        read_measurements(path, unit_system(SLAB))
    assert err.value.field == "data.csv: youngs_modulus [Pa]"
