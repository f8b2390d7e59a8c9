"""cosim.mapping: map entries, unit conversions, the affine maps, the role check."""

from __future__ import annotations

import math

import pytest
from fmpy.model_description import ModelDescription, ScalarVariable

from cosim.mapping import (
    ComponentMap,
    MappingError,
    VariableMap,
    build_map,
    fit_report,
    likely_pairing,
    mapped_description,
    parse_entry,
    parse_option,
    unit_conversion,
)

PITCH_UNITS = {"theta_ref": "rad", "theta": "rad", "omega_z": "rad/s", "delta_h": "rad"}


def _md(variables: list[tuple[str, str, str | None, str | None]]) -> ModelDescription:
    md = ModelDescription()
    md.fmiVersion = "2.0"
    for vr, (name, causality, unit, start) in enumerate(variables):
        v = ScalarVariable(name=name, valueReference=vr, causality=causality, type="Real")
        v.unit, v.start = unit, start
        md.modelVariables.append(v)
    return md


FOREIGN = _md([("ref_deg", "input", "deg", "2.0"), ("pitch_deg", "input", "deg", None),
               ("q_dps", "input", "deg/s", None), ("rudder", "output", "deg", None),
               ("Kp", "parameter", None, "0.35")])


def test_unit_table_conversions():
    assert unit_conversion("deg", "rad") == (pytest.approx(math.pi / 180), 0.0)
    assert unit_conversion("rad", "deg") == (pytest.approx(180 / math.pi), 0.0)
    assert unit_conversion("mm", "m") == (pytest.approx(1e-3), 0.0)
    assert unit_conversion("g/s", "kg/s") == (pytest.approx(1e-3), 0.0)
    assert unit_conversion("1", "") == (1.0, 0.0)
    with pytest.raises(MappingError, match="cannot convert 'deg' \\(angle\\) to 'm'"):
        unit_conversion("deg", "m")
    with pytest.raises(MappingError, match="state gain"):
        unit_conversion("furlong", "m")


def test_entries_from_the_file_and_from_the_command_line():
    assert parse_entry("map.theta", "theta", "pitch_deg") == {"var": "pitch_deg"}
    assert parse_option("pitch.theta_ref=ref_deg:deg") == (
        "pitch", "theta_ref", {"var": "ref_deg", "unit": "deg"})
    assert parse_option("pitch.delta_h=rudder:deg:gain=-1") == (
        "pitch", "delta_h", {"var": "rudder", "unit": "deg", "gain": -1.0})
    with pytest.raises(MappingError, match="did you mean 'gain'"):
        parse_entry("map.x", "x", {"var": "y", "gainn": 2.0})
    with pytest.raises(MappingError, match="gain must not be 0"):
        parse_entry("map.x", "x", {"var": "y", "gain": 0})
    with pytest.raises(MappingError, match="expected component.role_variable"):
        parse_option("theta_ref")


def test_the_affine_maps_combine_units_gain_and_offset():
    entries = {"theta_ref": {"var": "ref_deg"}, "delta_h": {"var": "rudder", "gain": -1.0},
               "theta": {"var": "pitch_deg", "offset": 0.5}}
    cmap, problems = build_map(entries, FOREIGN, PITCH_UNITS)
    assert problems == []
    d = math.pi / 180
    assert cmap.maps["theta_ref"].gain == pytest.approx(d)  # from the declared 'deg'
    assert cmap.maps["delta_h"].gain == pytest.approx(-d)
    assert cmap.maps["theta"].offset == 0.5
    m = cmap.maps["theta"]
    assert m.to_fmu(m.to_role(3.0)) == pytest.approx(3.0)
    assert cmap.to_fmu("theta_ref", 0.1) == ("ref_deg", pytest.approx(0.1 / d))
    gains, offsets = cmap.arrays(["theta_ref", "omega_z"])
    assert gains == [pytest.approx(d), 1.0] and offsets == [0.0, 0.0]
    # a pure renaming costs nothing: no arrays
    assert ComponentMap({"a": VariableMap("a", "b")}).arrays(["a"]) is None


def test_a_stated_unit_overrides_an_undeclared_one():
    bare = _md([("u", "input", None, None)])
    cmap, problems = build_map({"theta_ref": {"var": "u", "unit": "deg"}}, bare, PITCH_UNITS)
    assert problems == [] and cmap.maps["theta_ref"].gain == pytest.approx(math.pi / 180)
    cmap, _ = build_map({"theta_ref": {"var": "u"}}, bare, PITCH_UNITS)
    assert cmap.maps["theta_ref"].gain == 1.0  # undeclared: taken to be the role's unit


def test_map_problems_are_named():
    _, problems = build_map({"theta": {"var": "pitch_dg"}, "delta_h": {"var": "Kp"},
                             "omega_z": {"var": "q_dps", "unit": "m"}}, FOREIGN, PITCH_UNITS)
    text = " | ".join(problems)
    assert "no variable 'pitch_dg' (did you mean 'pitch_deg'?)" in text
    assert "Kp is a parameter" in text
    assert "cannot convert 'm' (length) to 'rad/s'" in text


def test_the_mapped_description_shows_role_names_and_units():
    cmap, _ = build_map({"theta_ref": {"var": "ref_deg"}, "delta_h": {"var": "rudder",
                                                                      "gain": -1.0}},
                        FOREIGN, PITCH_UNITS)
    md = mapped_description(FOREIGN, cmap, PITCH_UNITS)
    names = {v.name: v for v in md.modelVariables}
    assert {"theta_ref", "delta_h", "pitch_deg", "Kp"} <= set(names)
    assert names["theta_ref"].unit == "rad" and names["theta_ref"].valueReference == 0
    assert float(names["theta_ref"].start) == pytest.approx(2.0 * math.pi / 180)
    assert FOREIGN.modelVariables[0].name == "ref_deg"  # the FMU's own is untouched


def test_the_role_check_pairs_by_causality_unit_and_name():
    role_vars = [(n, "output" if n == "delta_h" else "input", u) for n, u in PITCH_UNITS.items()]
    pairing = likely_pairing(role_vars, FOREIGN)
    assert {k: v.name for k, v in pairing.items()} == {
        "theta_ref": "ref_deg", "theta": "pitch_deg", "omega_z": "q_dps", "delta_h": "rudder"}
    report = fit_report("pitch", "pitch", role_vars, FOREIGN, "Foreign.fmu")
    assert "[components.pitch.map]" in report
    assert 'theta_ref = { var = "ref_deg" }' in report
    assert 'delta_h = { var = "rudder" }' in report
    assert "rad/s" in report and "deg/s" in report
