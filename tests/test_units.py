"""Physical units: SI scales checked against values computed by hand (no pint in the references)."""

from __future__ import annotations

import math

import pytest

import virtlab
from virtlab.errors import InputError
from virtlab.units import resolve_omega, unit_system

# A 10 um cell, membrane modulus 2e-19 J (about 50 kT), slab depth 5 um:
# kappa = k_b d = 1e-24 J m; energy kappa/R = 1e-19 J; force kappa/R^2 = 1e-14 N;
# stiffness kappa/R^3 = 1e-9 N/m; pressure k_b/R^3 = 2e-19/1e-15 = 2e-4 Pa.
SLAB = {"cell_radius": "10 um", "bending_rigidity": "2e-19 J", "slab_depth": "5 um"}
LINE = {"cell_perimeter": f"{2 * math.pi * 20} um", "bending_rigidity": "8e-24 J*m"}  # R = 20 um


def _protocol(units: dict, **extra) -> dict:
    return {
        "protocol": "biaxial_pressure",
        "lattice": "square",
        "load": {"measure": "area_strain", "start": -0.02, "stop": "failure", "points": 6},
        "solver": "analytic",
        "units": units,
        **extra,
    }


def test_slab_scales_match_hand_computation():
    s = unit_system(SLAB).scales
    assert s["length"].to("m").magnitude == pytest.approx(1e-5)
    assert s["energy"].to("J").magnitude == pytest.approx(1e-19)
    assert s["force"].to("N").magnitude == pytest.approx(1e-14)
    assert s["stiffness"].to("N/m").magnitude == pytest.approx(1e-9)
    assert s["pressure"].to("Pa").magnitude == pytest.approx(2e-4)


def test_line_form_pressure_is_force_per_length():
    # kappa = 8e-24 J m, R = 2e-5 m: force 8e-24/4e-10 = 2e-14 N; pressure 8e-24/8e-15 = 1e-9 N/m
    s = unit_system(LINE).scales
    assert s["force"].to("N").magnitude == pytest.approx(2e-14)
    assert s["pressure"].to("N/m").magnitude == pytest.approx(1e-9)


def test_omega_is_adhesion_energy_times_radius_squared_over_rigidity():
    # W R^2 / k_b = 1e-8 * 1e-10 / 2e-19 = 5; the slab depth cancels
    system = unit_system({**SLAB, "adhesion_energy": "1e-8 J/m^2"})
    assert system.omegas == pytest.approx((5.0,))
    deeper = unit_system({**SLAB, "slab_depth": "50 um", "adhesion_energy": "1e-8 J/m^2"})
    assert deeper.omegas == pytest.approx((5.0,))


def test_resolve_omega_derives_omega_for_validation():
    data = resolve_omega(_protocol({**SLAB, "adhesion_energy": ["1e-8 J/m^2", "2e-8 J/m^2"]}))
    assert data["omega"] == pytest.approx([5.0, 10.0])
    protocol = virtlab.load_protocol(data)
    assert protocol.omega == pytest.approx((5.0, 10.0))
    # round trip: omega and adhesion energy both present and consistent is accepted
    assert resolve_omega(protocol.to_dict())["omega"] == pytest.approx([5.0, 10.0])


def test_resolve_omega_rejects_contradicting_omega():
    with pytest.raises(InputError, match="give omega or units.adhesion_energy, not both"):
        resolve_omega(_protocol({**SLAB, "adhesion_energy": "1e-8 J/m^2"}, omega=3))


def test_weak_adhesion_is_reported_in_physical_terms():
    with pytest.raises(InputError) as err:
        unit_system({**SLAB, "adhesion_energy": "6e-10 J/m^2"})  # omega = 0.3
    assert err.value.field == "units.adhesion_energy"
    assert "gives omega = 0.3 <= 1" in str(err.value)
    assert "2e-09 J/m" in str(err.value)  # the threshold k_b / R^2


@pytest.mark.parametrize(
    "units, field",
    [
        ({"bending_rigidity": "2e-19 J", "slab_depth": "5 um"}, "units.cell_radius"),
        ({**SLAB, "cell_perimeter": "60 um"}, "units.cell_radius"),
        ({"cell_radius": "10", "bending_rigidity": "1e-24 J*m"}, "units.cell_radius"),
        ({"cell_radius": "10 kg", "bending_rigidity": "1e-24 J*m"}, "units.cell_radius"),
        ({"cell_radius": "10 um", "bending_rigidity": "1e-13 J/m"}, "units.bending_rigidity"),
        ({"cell_radius": "10 um", "bending_rigidity": "2e-19 J"}, "units.slab_depth"),
        ({**LINE, "slab_depth": "5 um"}, "units.slab_depth"),
        ({**LINE, "adhesion_energy": "1e-4 J/m^2"}, "units.adhesion_energy"),
        ({**SLAB, "colour": "red"}, "units.colour"),
        ({**SLAB, "cell_radius": "-3 um"}, "units.cell_radius"),
    ],
)
def test_bad_units_block_names_the_field(units, field):
    with pytest.raises(InputError) as err:
        unit_system(units)
    assert err.value.field == field


def test_run_adds_si_columns_scaled_from_dimensionless_ones():
    protocol = virtlab.load_protocol(resolve_omega(_protocol({**SLAB, "adhesion_energy": "1e-8 J/m^2"})))
    result = virtlab.run(protocol)
    s = result.summary.iloc[0]
    assert s["bulk_modulus_Pa"] == pytest.approx(s["bulk_modulus"] * 2e-4)
    assert s["failure_pressure_Pa"] == pytest.approx(s["failure_pressure"] * 2e-4)
    assert s["R0_m"] == pytest.approx(s["R0"] * 1e-5)
    assert s["adhesion_energy_J_per_m2"] == pytest.approx(1e-8)
    c = result.curve
    assert (c["force_N"] / c["force"]).dropna().to_numpy() == pytest.approx(1e-14)
    assert (c["energy_J"] / c["energy"]).dropna().to_numpy() == pytest.approx(1e-19)
    assert (c["pressure_Pa"] / c["pressure"]).dropna().to_numpy() == pytest.approx(2e-4)


def test_chain_keeps_missing_pressure_missing():
    data = resolve_omega({**_protocol({**SLAB, "adhesion_energy": "1e-8 J/m^2"}), "protocol": "uniaxial_pull", "lattice": "chain",
                          "load": {"measure": "strain", "start": -0.1, "stop": "failure", "points": 4}})
    result = virtlab.run(virtlab.load_protocol(data))
    assert result.summary["failure_pressure_Pa"].isna().all()
    assert result.summary["youngs_modulus_Pa"].iloc[0] == pytest.approx(result.summary["youngs_modulus"].iloc[0] * 2e-4)


def test_describe_states_the_conversion():
    text = unit_system({**SLAB, "adhesion_energy": "1e-8 J/m^2"}).describe()
    assert "slab form" in text and "ω = 5" in text and "0.0002 Pa" in text
