"""Parameter specs: one declaration per FMU parameter, checked in the master and inside the FMU.

References: the FMI 2.0 standard (section 2.2.7: the variable types Real, Integer, Boolean, String,
and a value of one type is not a value of another), the physics of each parameter (a mass or a
stiffness is positive, a damping or a friction coefficient non-negative, a Poisson's ratio in
[0, 0.5)), and the project's naming convention, which writes each parameter's SI unit into its name
(``pad_stiffness_N_per_m``): the declared unit must be the one the name promises.
"""
import math

import fmpy
import pytest

from fmus.build import FMU_SPECS, adapter_module
from fmus.parameters import ParameterSpec, parameter_problems, type_problem
from orchestrator.errors import FmuError
from orchestrator.slave import FmuSlave

NAMES = sorted(FMU_SPECS)
# name suffix -> FMI unit name, longest suffixes first; names without a unit suffix are dimensionless or text
SUFFIX_UNITS = (("_N_s_per_m2", "N.s/m2"), ("_N_m_per_rad", "N.m/rad"), ("_N_s_per_m", "N.s/m"), ("_N_per_m2", "N/m2"),
                ("_kg_per_m3", "kg/m3"), ("_per_m_kg", "kg/m"), ("_N_per_m", "N/m"), ("_m_per_s", "m/s"),
                ("_kg_m2", "kg.m2"), ("_N_m2", "N.m2"), ("_kg_m", "kg.m"), ("_Pa", "Pa"), ("_Hz", "Hz"), ("_rad", "rad"),
                ("_kg", "kg"), ("_N", "N"), ("_m", "m"), ("_s", "s"))


def unit_in_name(name: str) -> str:
    return next((unit for suffix, unit in SUFFIX_UNITS if name.endswith(suffix)), "")


def test_fmi_type_follows_the_default_and_types_do_not_mix():
    assert [ParameterSpec(d, "", "x").fmi_type for d in (True, 3, 3.0, "a")] == ["Boolean", "Integer", "Real", "String"]
    assert type_problem(True, "Boolean") is None and type_problem("false", "Boolean")
    assert type_problem(1, "Boolean") and type_problem(1.0, "Boolean")
    assert type_problem(60, "Integer") is None and type_problem(60.0, "Integer") and type_problem(True, "Integer")
    assert type_problem(2, "Real") is None and type_problem(2.5, "Real") is None
    assert type_problem(True, "Real") and type_problem("1.0", "Real")
    assert type_problem("x", "String") is None and type_problem(1, "String")


def test_numbers_are_finite_and_inside_their_bounds():
    spec = ParameterSpec(0.5, "", "a ratio", low=0.0, high=1.0, high_open=True)
    assert [spec.problem(v) is None for v in (0.0, 0.5, 0.999)] == [True] * 3
    for bad in (-1e-12, 1.0, 2.0, math.nan, math.inf, -math.inf):
        assert f"expected a finite number in [0, 1), got {bad!r}" == spec.problem(bad)
    free = ParameterSpec(0.0, "m", "a position")
    assert free.problem(-1e9) is None and free.problem(math.nan) == "expected a finite number m, got nan"
    count = ParameterSpec(8, "", "a count", low=1)
    assert count.problem(1) is None and count.problem(0) == "expected a whole number in [1, inf), got 0"


def test_strings_are_limited_to_their_choices_and_every_problem_is_listed():
    specs = {"law": ParameterSpec("a", "", "a law", choices=("a", "b")), "k": ParameterSpec(1.0, "N/m", "k", low=0.0)}
    assert parameter_problems({"law": "b", "k": 2}, specs) == []
    assert parameter_problems({"law": "c", "k": -1.0, "unknown": 3}, specs) == [
        "law: expected one of 'a', 'b', got 'c'", "k: expected a finite number in [0, inf) N/m, got -1.0"]


def test_a_spec_refuses_a_default_it_would_reject_and_an_empty_description():
    with pytest.raises(ValueError, match="violates its own spec"):
        ParameterSpec(0.0, "kg", "a mass", low=0.0, low_open=True)
    with pytest.raises(ValueError, match="no description"):
        ParameterSpec(1.0, "kg", " ")
    with pytest.raises(ValueError, match="choices"):
        ParameterSpec(1.0, "", "x", choices=("a",))


@pytest.mark.parametrize("name", NAMES)
def test_every_parameter_is_declared_with_unit_bounds_and_description(name):
    specs = adapter_module(name).parameter_specs()
    assert adapter_module(name).default_parameters() == {k: s.default for k, s in specs.items()}
    for pname, spec in specs.items():
        assert isinstance(spec, ParameterSpec), pname
        assert len(spec.description.split()) >= 2, pname  # a description, not a placeholder
        assert spec.unit == unit_in_name(pname), (pname, spec.unit)
        assert spec.problem(spec.default) is None, pname
        if spec.fmi_type == "Real":
            assert spec.problem(math.nan) and spec.problem(math.inf), pname
        if pname.endswith(("_kg", "_kg_m2", "stiffness_N_per_m", "_EI_N_m2", "_Pa", "length_m", "spacing_m")) \
                and "damping" not in pname and "unbalance" not in pname:
            assert spec.problem(0.0) and spec.problem(-1.0), f"{pname}: a mass, stiffness or length must be > 0"
        if pname.endswith(("damping_N_s_per_m", "damping_N_s_per_m2", "unbalance_kg_m", "unbalance_kg_m2")) \
                or pname == "friction_coefficient":  # 0: no damping, a balanced wheel, no friction
            assert spec.problem(0.0) is None and spec.problem(-1.0), f"{pname}: must be >= 0"


@pytest.mark.parametrize("name", NAMES)
def test_the_built_fmu_declares_exactly_the_specs(built_fmus, name):
    specs = adapter_module(name).parameter_specs()
    md = fmpy.read_model_description(str(built_fmus[name]))
    params = {v.name: v for v in md.modelVariables if v.causality == "parameter"}
    assert set(params) == set(specs)
    for pname, var in params.items():
        spec = specs[pname]
        assert var.type == spec.fmi_type and var.description == spec.description, pname
        start = {"Boolean": lambda s: s == "true", "Integer": int, "Real": float, "String": str}[var.type](var.start)
        assert start == pytest.approx(spec.default, rel=1e-15) if var.type == "Real" else start == spec.default, pname


@pytest.mark.parametrize("name, values, text", [
    ("flexible_bogie", {"speed_m_per_s": -1.0}, "speed_m_per_s: expected a finite number in [0, inf) m/s, got -1.0"),
    ("rigid_bogie", {"frame_mass_kg": 0.0}, "frame_mass_kg: expected a finite number in (0, inf) kg, got 0.0"),
    ("lumped_periodic", {"first_sleeper_x_m": math.nan}, "first_sleeper_x_m: expected a finite number m, got nan"),
    ("discrete_beam", {"n_bays": 0}, "n_bays: expected a whole number in [1, inf), got 0"),
    ("winkler", {"input_interpolation": "cubic"}, "input_interpolation: expected one of 'hold', 'linear', got 'cubic'"),
    ("hertz", {"creep_law": "kalker"}, "creep_law: expected one of 'none', 'linear', 'fastsim', 'she', got 'kalker'"),
])
def test_a_bad_value_set_by_another_master_fails_the_fmu_naming_the_parameter(built_fmus, name, values, text):
    """Through the FMI calls alone (no check in the master): initialisation logs the error, every step fails."""
    slave = FmuSlave(f"bad_{name}", built_fmus[name], values)
    try:
        slave.select_ports([], [])
        slave.instantiate(0.0)
        slave.exit_initialization()
        assert any("[fmi2Error]" in m and text in m for m in slave.messages), slave.messages
        with pytest.raises(FmuError) as info:
            slave.do_step(0.0, 1e-4, rollback_possible=False)
        assert any(text in m for m in info.value.messages)
    finally:
        slave.close()
