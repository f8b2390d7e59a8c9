"""System files: every check names the file, the entry and what is wrong."""

from __future__ import annotations

from pathlib import Path

import pytest

from cosim.scenarios import list_scenarios, scenario_names, scenario_path
from cosim.system import (
    SystemFileError,
    load_system,
    parse_assignment,
    parse_value,
    rescaled_multiple,
)

from .conftest import write_system
from .fakes import write_description_fmu

BASE = """
[components.gain]
fmu = "TestGain.fmu"

[components.integ]
fmu = "TestIntegrator.fmu"

[experiment]
stop_time = 1.0
step = 0.01
"""


def errors_of(path: Path, fmu_dir: Path, **kwargs) -> list[str]:
    with pytest.raises(SystemFileError) as info:
        load_system(path, fmu_dir=fmu_dir, **kwargs)
    for e in info.value.errors:
        assert e.startswith(f"{path}: "), e  # every message names the file
    return info.value.errors


def only_error(path: Path, fmu_dir: Path, **kwargs) -> str:
    errors = errors_of(path, fmu_dir, **kwargs)
    assert len(errors) == 1, errors
    return errors[0]


@pytest.fixture
def units_dir(tmp_path: Path, fmu_dir: Path) -> Path:
    """The test FMUs plus description-only FMUs with units and an Integer output."""
    folder = tmp_path / "fmus"
    folder.mkdir()
    for f in fmu_dir.glob("Test*.fmu"):
        (folder / f.name).symlink_to(f)
    write_description_fmu(folder / "Meters.fmu", "Meters", [
        ("depth", "output", "Real", "m", None), ("count", "output", "Integer", "", None),
        ("speed", "input", "Real", "m/s", 1.0), ("length", "input", "Real", "m", 0.0)])
    write_description_fmu(folder / "NoStart.fmu", "NoStart", [
        ("u", "input", "Real", "", None), ("y", "output", "Real", "", None)])
    return folder


def test_a_good_system_loads(tmp_path, fmu_dir):
    path = write_system(tmp_path, BASE + """
        [connections]
        gain.y = "integ.u"    # an unquoted dotted key works too
        """)
    system = load_system(path, fmu_dir=fmu_dir)
    assert [(c.source, c.target) for c in system.connections] == [("gain.y", "integ.u")]
    assert system.order == ["gain", "integ"] and system.algorithm == "gauss-seidel"
    assert system.record == ["gain.y", "integ.x"]  # default: every output
    assert system.n_steps == 100 and system.output_every == 1


def test_unknown_component(tmp_path, fmu_dir):
    path = write_system(tmp_path, BASE + '[connections]\n"gian.y" = "integ.u"\n')
    e = only_error(path, fmu_dir)
    assert "connections 'gian.y' -> 'integ.u'" in e
    assert "no component named 'gian'" in e and "did you mean 'gain'" in e


def test_unknown_variable(tmp_path, fmu_dir):
    path = write_system(tmp_path, BASE + '[connections]\n"gain.yy" = "integ.u"\n')
    e = only_error(path, fmu_dir)
    assert "connections 'gain.yy' -> 'integ.u'" in e
    assert "component 'gain' (TestGain.fmu) has no variable 'yy'" in e


def test_output_driven_into_output(tmp_path, fmu_dir):
    path = write_system(tmp_path, BASE + '[connections]\n"gain.y" = "integ.x"\n')
    e = only_error(path, fmu_dir)
    assert "integ.x is an output, not an input" in e


def test_input_cannot_feed_an_input(tmp_path, fmu_dir):
    path = write_system(tmp_path, BASE + '[connections]\n"gain.u" = "integ.u"\n')
    e = only_error(path, fmu_dir)
    assert "gain.u is an input: only outputs feed inputs" in e


def test_parameter_cannot_feed_an_input(tmp_path, fmu_dir):
    path = write_system(tmp_path, BASE + '[connections]\n"gain.k" = "integ.u"\n')
    assert "gain.k is a parameter: only outputs feed inputs" in only_error(path, fmu_dir)


def test_input_driven_twice(tmp_path, fmu_dir):
    path = write_system(tmp_path, BASE + """
        [connections]
        "gain.y" = "integ.u"

        [signals.extra]
        kind = "constant"
        value = 1.0
        targets = "integ.u"
        """)
    e = only_error(path, fmu_dir)
    assert "integ.u: input driven twice" in e and "gain.y" in e and "signal extra" in e


def test_unit_mismatch(tmp_path, units_dir):
    path = write_system(tmp_path, """
        [components.m]
        fmu = "Meters.fmu"

        [signals.v]
        kind = "constant"
        value = 70.0
        unit = "m"
        targets = "m.speed"

        [connections]
        "m.depth" = "m.speed"

        [experiment]
        stop_time = 1.0
        step = 0.1
        """)
    errors = errors_of(path, units_dir)
    assert any("connections 'm.depth' -> 'm.speed'" in e
               and "unit mismatch: m.depth is in 'm', m.speed in 'm/s'" in e for e in errors)
    assert any("signals.v" in e and "unit mismatch" in e for e in errors)


def test_dimensionless_into_meters_is_a_unit_mismatch(tmp_path, units_dir):
    path = write_system(tmp_path, """
        [components.gain]
        fmu = "TestGain.fmu"

        [components.m]
        fmu = "Meters.fmu"

        [connections]
        "gain.y" = "m.length"

        [experiment]
        stop_time = 1.0
        step = 0.1
        """)
    assert "gain.y is in '1', m.length in 'm'" in only_error(path, units_dir)


def test_type_mismatch(tmp_path, units_dir):
    path = write_system(tmp_path, """
        [components.m]
        fmu = "Meters.fmu"

        [components.gain]
        fmu = "TestGain.fmu"

        [connections]
        "m.count" = "gain.u"

        [experiment]
        stop_time = 1.0
        step = 0.1
        """)
    e = only_error(path, units_dir)
    assert "type mismatch: m.count is Integer, gain.u is Real" in e


def test_undriven_input_without_start(tmp_path, units_dir):
    path = write_system(tmp_path, """
        [components.n]
        fmu = "NoStart.fmu"

        [experiment]
        stop_time = 1.0
        step = 0.1
        """)
    # FMPy refuses such a model description already (FMI 2.0 wants a start on inputs);
    # the loader reports it for the component
    e = only_error(path, units_dir)
    assert "components.n: cannot read the model description" in e
    assert 'Variable "u"' in e and "no start value" in e


def test_undriven_input_with_start_is_fine(tmp_path, fmu_dir):
    load_system(write_system(tmp_path, BASE), fmu_dir=fmu_dir)  # gain.u, integ.u: start 0


def test_missing_fmu(tmp_path, fmu_dir):
    path = write_system(tmp_path, BASE.replace("TestGain.fmu", "Vehicle2.fmu"))
    e = only_error(path, fmu_dir)
    assert "components.gain: FMU not found" in e and "Vehicle2.fmu" in e
    assert "supercav build" in e


def test_fmu_path_absolute_or_relative_to_the_fmu_folder(tmp_path, fmu_dir):
    other = tmp_path / "elsewhere"
    other.mkdir()
    (other / "TestGain.fmu").symlink_to(fmu_dir / "TestGain.fmu")
    path = write_system(tmp_path, BASE.replace('"TestGain.fmu"', f'"{other}/TestGain.fmu"'))
    system = load_system(path, fmu_dir=fmu_dir)
    assert system.components["gain"].fmu == other / "TestGain.fmu"
    assert system.components["integ"].fmu == fmu_dir / "TestIntegrator.fmu"


@pytest.mark.parametrize("spec, message", [
    ('kind = "stair"\ntargets = "gain.u"', "unknown kind 'stair'"),
    ('kind = "step"\ntargets = "gain.u"', "a step signal needs the field 'final'"),
    ('kind = "sine"\namplitude = 1.0\nfrequency = 1.0\nomega = 6.0\ntargets = "gain.u"',
     "exactly one of frequency (Hz) and omega (rad/s), got frequency and omega"),
    ('kind = "table"\ntime = [0.0, 2.0, 1.0]\nvalue = [0, 1, 2]\ntargets = "gain.u"',
     "time must be non-decreasing"),
    ('kind = "table"\ntime = [0.0, 1.0]\nvalue = [0]\ntargets = "gain.u"',
     "time and value must have the same length"),
    ('kind = "ramp"\nfinal = 1.0\nduration = -1.0\ntargets = "gain.u"',
     "duration must be >= 0"),
    ('kind = "constant"\nvalue = "high"\ntargets = "gain.u"', "value must be a finite number"),
    ('kind = "constant"\nvalue = 1.0\nslope = 2\ntargets = "gain.u"', "unknown field 'slope'"),
    ('kind = "constant"\nvalue = 1.0', "targets must be an input name"),
    ('kind = "constant"\nvalue = 1.0\ntargets = "gain.y"', "gain.y is an output, not an input"),
])
def test_bad_signal_spec(tmp_path, fmu_dir, spec, message):
    path = write_system(tmp_path, BASE + "[signals.cmd]\n" + spec + "\n")
    e = only_error(path, fmu_dir)
    assert "signals.cmd: " in e and message in e


def test_all_errors_are_collected(tmp_path, fmu_dir):
    path = write_system(tmp_path, BASE + """
        conections = 1

        [connections]
        "gain.nope" = "integ.u"
        "gain.y" = "integ.x"

        [record]
        variables = ["integ.q"]
        """)
    errors = errors_of(path, fmu_dir)
    assert len(errors) == 4
    with pytest.raises(SystemFileError) as info:
        load_system(path, fmu_dir=fmu_dir)
    assert str(info.value).startswith("4 problems:")
    assert "\n" not in info.value.one_line()


def test_unknown_entries_and_fields(tmp_path, fmu_dir):
    path = write_system(tmp_path, """
        [components.gain]
        fmu = "TestGain.fmu"
        params = { k = 1.0 }

        [experiment]
        stop_time = 1.0
        step = 0.01
        stop = 2.0
        """)
    errors = errors_of(path, fmu_dir)
    assert any("components.gain: unknown field 'params' (did you mean 'parameters'?)" in e
               for e in errors)
    assert any("experiment.stop: unknown field" in e for e in errors)


@pytest.mark.parametrize("experiment, message", [
    ("stop_time = 1.0\nstep = 0.3", "is not a whole number of steps"),
    ("stop_time = 1.0\nstep = -0.1", "experiment.step: must be positive"),
    ("stop_time = 0.0\nstep = 0.1", "experiment.stop_time: must be after start_time"),
    ("step = 0.1", "experiment: needs stop_time"),
])
def test_bad_experiment(tmp_path, fmu_dir, experiment, message):
    path = write_system(tmp_path, '[components.gain]\nfmu = "TestGain.fmu"\n[experiment]\n'
                        + experiment + "\n")
    assert message in only_error(path, fmu_dir)


def test_record_interval_must_be_a_multiple_of_the_step(tmp_path, fmu_dir):
    path = write_system(tmp_path, BASE + "[record]\ninterval = 0.015\n")
    assert "record.interval: 0.015 s is not a whole number of steps" in only_error(path,
                                                                                    fmu_dir)


def test_order_must_name_every_component_once(tmp_path, fmu_dir):
    path = write_system(tmp_path, BASE + '[algorithm]\norder = ["gain", "gain", "foo"]\n')
    errors = errors_of(path, fmu_dir)
    assert any("no component named 'foo'" in e for e in errors)
    assert any("lists gain more than once" in e for e in errors)
    assert any("does not list integ" in e for e in errors)


def test_bad_method(tmp_path, fmu_dir):
    path = write_system(tmp_path, BASE + '[algorithm]\nmethod = "newton"\n')
    assert "algorithm.method: unknown method 'newton'" in only_error(path, fmu_dir)


@pytest.mark.parametrize("params, message", [
    ('{ kk = 1.0 }', "TestGain.fmu has no variable 'kk' (did you mean 'k'?)"),
    ('{ k = "two" }', "k is Real: expected a finite number, got 'two'"),
    ('{ k = true }', "k is Real: expected a finite number"),
    ('{ y = 1.0 }', "y is an output; only parameters and input start values can be set"),
])
def test_bad_parameters(tmp_path, fmu_dir, params, message):
    path = write_system(tmp_path, BASE.replace('fmu = "TestGain.fmu"',
                                               f'fmu = "TestGain.fmu"\nparameters = {params}'))
    e = only_error(path, fmu_dir)
    assert "components.gain.parameters" in e and message in e


def test_overrides_set_parameters_and_signal_fields(tmp_path, fmu_dir):
    path = write_system(tmp_path, BASE + """
        [signals.cmd]
        kind = "step"
        final = 1.0
        targets = "gain.u"
        """)
    system = load_system(path, fmu_dir=fmu_dir, overrides=["gain.k=4", "cmd.final=2.5"],
                         stop_time=0.5, step=0.05)
    assert system.components["gain"].parameters["k"] == 4.0
    assert system.signals["cmd"].params["final"] == 2.5
    assert system.stop_time == 0.5 and system.step == 0.05
    e = only_error(path, fmu_dir, overrides={"gian.k": 1})
    assert "--set gian.k=1: no component or signal named 'gian'" in e
    e = only_error(path, fmu_dir, overrides={"gain.k": "x"})
    assert "--set gain.k='x'" in e and "expected a finite number" in e


def test_parse_command_line_values():
    assert parse_value("3") == 3 and parse_value("2.5") == 2.5 and parse_value("true") is True
    assert parse_value("logvinovich") == "logvinovich" and parse_value('"a b"') == "a b"
    assert parse_assignment("vehicle.planing_law=logvinovich") == (
        "vehicle.planing_law", "logvinovich")
    with pytest.raises(SystemFileError):
        parse_assignment("novalue")


def test_wildcards_expand_against_the_fmus(tmp_path, contract_dir):
    path = write_system(tmp_path, """
        [components.vehicle]
        fmu = "Vehicle.fmu"

        [components.cavity]
        fmu = "Cavity.fmu"

        [connections]
        "cavity.station[*].*" = "vehicle.station[*].*"
        "vehicle.attitude.*" = "cavity.attitude.*"

        [experiment]
        stop_time = 1.0
        step = 0.001

        [record]
        variables = ["vehicle.station[*].radius", "vehicle.depth"]
        """)
    system = load_system(path, fmu_dir=contract_dir)
    targets = {c.target for c in system.connections}
    assert "vehicle.station[20].axis_velocity.z" in targets
    assert "cavity.attitude.theta" in targets
    assert len([t for t in targets if t.startswith("vehicle.station[")]) == 120
    assert system.record[:2] == ["vehicle.station[1].radius", "vehicle.station[2].radius"]
    assert len(system.record) == 21


def test_a_pattern_that_matches_nothing(tmp_path, contract_dir):
    path = write_system(tmp_path, """
        [components.vehicle]
        fmu = "Vehicle.fmu"

        [components.cavity]
        fmu = "Cavity.fmu"

        [connections]
        "cavity.stations[*].*" = "vehicle.station[*].*"

        [experiment]
        stop_time = 1.0
        step = 0.001
        """)
    assert "matches no output of cavity" in only_error(path, contract_dir)


def test_unknown_scenario_or_file(tmp_path):
    with pytest.raises(SystemFileError, match="no such system file or built-in scenario"):
        load_system(tmp_path / "nothing.toml")
    with pytest.raises(SystemFileError, match="did you mean 'depth-dqn-adrc'"):
        load_system("depth-dqn-adrcc")


def test_invalid_toml(tmp_path, fmu_dir):
    path = write_system(tmp_path, "[components\n")
    assert "not valid TOML" in only_error(path, fmu_dir)


# ------------------------------------------------------------------------------ scenarios
EXPECTED_SCENARIOS = {"uncontrolled", "pitch-adrc-sine", "depth-adrc-constant-cavity",
                      "depth-fixed-ventilation", "depth-dqn-adrc", "depth-dqn-pid", "dqn-eq59",
                      "cavity-hold-dqn", "turn-dive-adrc", "turn-dive-pid"}


def test_the_built_in_scenarios_are_there_with_descriptions():
    assert set(scenario_names()) == EXPECTED_SCENARIOS
    for name, description in list_scenarios():
        assert description and "\n" not in description, name
    assert scenario_path("depth-dqn-adrc").name == "depth-dqn-adrc.toml"


@pytest.mark.parametrize("name", sorted(EXPECTED_SCENARIOS))
def test_scenarios_check_against_the_interface_contract(name, contract_dir):
    """Against the built FMUs where they exist, else against the contract's names."""
    system = load_system(name, fmu_dir=contract_dir)
    assert system.notes == []
    assert system.stop_time > 0 and system.step == 1e-4
    for comp in system.components.values():
        for v in comp.description.modelVariables:
            if v.causality == "input":
                assert system.driver_of(f"{comp.name}.{v.name}") or v.start is not None
    if "depth" in system.components:
        assert system.roles["depth"] == "vehicle.depth"
        # the controllers sample every 1 ms, the ventilation decides every 10 ms
        assert system.components["ventilation"].step_multiple == 100
        assert system.components["depth"].step_multiple == 10
        assert system.components["pitch"].step_multiple == 10
        assert system.components["vehicle"].step_multiple == 1
        assert len([c for c in system.connections if c.target.startswith("vehicle.station[")]
                   ) == 120


def test_roles_are_checked(tmp_path, fmu_dir):
    path = write_system(tmp_path, BASE.replace('fmu = "TestGain.fmu"',
                                               'fmu = "TestGain.fmu"\nrole = "pilot"'))
    assert "components.gain.role: unknown role 'pilot'" in only_error(path, fmu_dir)
    path = write_system(tmp_path, BASE.replace('fmu = "TestGain.fmu"',
                                               'fmu = "TestGain.fmu"\nrole = "pitch"'))
    e = only_error(path, fmu_dir)
    assert "TestGain.fmu lacks the pitch interface: missing input omega_z" in e


def test_metric_roles_are_checked(tmp_path, fmu_dir):
    path = write_system(tmp_path, BASE + """
        [metrics]
        depth = "integ.x"
        depth_ref = 5.0
        cavity = "gain.y"
        planing_force = ["gain.nope"]
        transient_s = -1
        """)
    errors = errors_of(path, fmu_dir)
    assert any("metrics.cavity: unknown role" in e for e in errors)
    assert any("metrics.planing_force" in e and "no variable 'nope'" in e for e in errors)
    assert any("metrics.transient_s: must be a non-negative number" in e for e in errors)
    assert len(errors) == 3


def test_set_on_a_driven_input_is_an_error(tmp_path, fmu_dir):
    path = write_system(tmp_path, BASE + '[connections]\n"gain.y" = "integ.u"\n')
    with pytest.raises(SystemFileError, match=r"--set integ.u=3: input integ.u is driven by "
                                              r"gain.y"):
        load_system(path, fmu_dir=fmu_dir, overrides=["integ.u=3"])
    load_system(path, fmu_dir=fmu_dir, overrides=["integ.x0=3"])  # a parameter is fine


def test_a_component_swapped_twice_is_an_error(tmp_path, fmu_dir):
    path = write_system(tmp_path, BASE)
    with pytest.raises(SystemFileError, match="--swap gain: given 2 times"):
        load_system(path, fmu_dir=fmu_dir, swaps=["gain=TestGain.fmu", "gain=TestGain.fmu"])


def test_an_expected_outcome_must_be_one_of_the_outcomes(tmp_path, contract_dir):
    path = write_system(tmp_path, """
        [components.vehicle]
        fmu = "Vehicle.fmu"

        [experiment]
        stop_time = 1.0
        step = 0.001

        [expected]
        outcome = "crash"
        why = "no"
        """)
    with pytest.raises(SystemFileError) as err:
        load_system(path, fmu_dir=contract_dir)
    text = str(err.value)
    assert "expected.outcome" in text and "expected.why" in text


def test_a_step_override_keeps_the_sampling_periods(tmp_path, fmu_dir):
    path = write_system(tmp_path, BASE.replace("step = 0.01", "step = 0.001") + """
        [experiment.step_multiples]
        gain = 10
        """)
    system = load_system(path, fmu_dir=fmu_dir)
    assert (system.components["gain"].step_multiple, system.components["integ"].step_multiple
            ) == (10, 1)
    # coarser: the gain still samples every 10 ms; finer: the same; a component without a
    # multiple steps at every macro step whatever the step
    for step, gain in ((0.002, 5), (0.01, 1), (0.0001, 100)):
        system = load_system(path, fmu_dir=fmu_dir, step=step)
        assert system.step == step and system.notes == []
        assert system.components["gain"].step_multiple == gain, step
        assert system.components["integ"].step_multiple == 1
    # a period the new step does not divide: the nearest whole number of steps, with a note
    system = load_system(path, fmu_dir=fmu_dir, step=0.004, output_interval=0.02)
    assert system.components["gain"].step_multiple == 2
    assert system.notes == ["components.gain: its sampling period 0.01 s (10 steps of 0.001 s) "
                            "is not a whole number of steps of 0.004 s: it samples every 2 "
                            "steps (0.008 s)"]
    system = load_system(path, fmu_dir=fmu_dir, step=0.05, output_interval=0.05)
    assert system.components["gain"].step_multiple == 1
    assert "it samples at every step (0.05 s)" in system.notes[0]


def test_rescaled_multiple():
    assert rescaled_multiple(10, 1e-4, 1e-3) == (1, None)
    assert rescaled_multiple(100, 1e-4, 1e-3) == (10, None)
    assert rescaled_multiple(100, 1e-4, 1e-4) == (100, None)
    assert rescaled_multiple(1, 1e-4, 1e-3) == (1, None)
    assert rescaled_multiple(1, 1e-3, 1e-5) == (1, None)
    assert rescaled_multiple(3, 1e-3, 2e-3)[0] == 2  # 3 ms at 2 ms: round(1.5)
