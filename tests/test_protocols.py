"""Protocol files: round trip to YAML, overrides, and one clear error per kind of bad input."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from virtlab import InputError, Protocol, load_protocol
from virtlab.protocols import BiaxialPressure, HexagonalCompression, LoadSchedule, UniaxialPull

ROOT = Path(__file__).resolve().parent.parent
SHIPPED = sorted((ROOT / "protocols").glob("*.yaml"))

BASE = {
    "name": "t",
    "protocol": "uniaxial_pull",
    "lattice": "chain",
    "omega": 4,
    "load": {"measure": "strain", "start": -0.1, "stop": "failure", "points": 5},
    "solver": "analytic",
}


@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: p.name)
def test_shipped_protocols_round_trip_through_yaml(path, tmp_path):
    protocol = load_protocol(path)
    again = tmp_path / "again.yaml"
    again.write_text(protocol.to_yaml())
    assert load_protocol(again) == protocol


def test_protocol_kinds_map_to_their_classes():
    assert isinstance(load_protocol(BASE), UniaxialPull)
    square = {**BASE, "protocol": "biaxial_pressure", "lattice": "square"}
    assert isinstance(load_protocol(square), BiaxialPressure)
    hexagonal = {**BASE, "protocol": "hexagonal_compression", "lattice": "hexagonal"}
    assert isinstance(load_protocol(hexagonal), HexagonalCompression)


def test_overrides_set_scalars_lists_and_nested_keys():
    protocol = load_protocol(BASE, ["omega=[2, 4, 8]", "load.points=7", "load.start=0.1"])
    assert protocol.omega == (2.0, 4.0, 8.0)
    assert protocol.load.points == 7 and protocol.load.start == 0.1
    assert load_protocol(BASE, ["omega=2.5"]).omega == (2.5,)
    assert load_protocol(BASE).with_overrides(["omega=3"]).omega == (3.0,)


@pytest.mark.parametrize(
    "change, field",
    [
        ({"omega": 1.0}, "omega"),
        ({"omega": 0.5}, "omega"),
        ({"omega": "four"}, "omega"),
        ({"omega": []}, "omega"),
        ({"omega": [2, 2]}, "omega"),
        ({"lattice": "triangular"}, "lattice"),
        ({"lattice": "square"}, "lattice"),
        ({"protocol": "shear"}, "protocol"),
        ({"colour": "red"}, "colour"),
        ({"solver": "fem"}, "solver"),
        ({"reduced_volume": 1.2}, "reduced_volume"),
        ({"reduced_volume": 0.9}, "solver"),
        ({"load": {"measure": "stress", "start": 0, "stop": 1, "points": 3}}, "load.measure"),
        ({"load": {"start": 0, "stop": 1, "points": 0}}, "load.points"),
        ({"load": {"start": 0, "stop": 1, "points": 2.5}}, "load.points"),
        ({"load": {"start": "x", "stop": 1, "points": 3}}, "load.start"),
        ({"load": {"start": 0, "stop": float("nan"), "points": 3}}, "load.stop"),
        ({"load": {"start": 0, "stop": 1, "points": 3, "speed": 2}}, "load.speed"),
        ({"output": {"movie": True}}, "output.movie"),
        ({"output": {"figures": "yes"}}, "output.figures"),
    ],
)
def test_bad_input_names_the_field(change, field):
    with pytest.raises(InputError) as info:
        load_protocol({**BASE, **change})
    assert info.value.field == field
    assert "\n" not in str(info.value)


def test_malformed_yaml_names_the_file_and_line(tmp_path):
    path = tmp_path / "bad.yaml"
    path.write_text("name: x\nomega: [1, 2\nload: {}\n")
    with pytest.raises(InputError) as info:
        load_protocol(path)
    assert info.value.field == str(path)
    assert "line" in str(info.value)


def test_schedule_past_failure_is_cut_at_the_failure_point():
    schedule = LoadSchedule("strain", -0.5, 2.0, 6)
    spacings, cut = schedule.spacings(1.0, 2.2)
    # requested spacings 0.5, 1.0, 1.5, 2.0, 2.5, 3.0 -> the last two are past failure
    assert cut
    np.testing.assert_allclose(spacings, [0.5, 1.0, 1.5, 2.0, 2.2], rtol=0, atol=1e-15)


def test_area_strain_schedule_converts_to_spacing():
    schedule = LoadSchedule("area_strain", -0.19, 0.21, 2)
    spacings, cut = schedule.spacings(2.0, 10.0)
    np.testing.assert_allclose(spacings, [2.0 * 0.9, 2.0 * 1.1], rtol=1e-15)
    assert not cut


def test_protocol_is_frozen():
    protocol = load_protocol(BASE)
    with pytest.raises(AttributeError):
        protocol.omega = (5.0,)  # type: ignore[misc]
    assert isinstance(protocol, Protocol)
