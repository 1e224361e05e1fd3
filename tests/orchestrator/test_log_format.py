"""The compact log format: each value once, every input rebuilt from the wiring, typed flat records.

References: the values the master really set and read, as an in-memory observer keeps them (every
input and output at every point), and google.protobuf decoding the records from the schema stored
in the file (an implementation independent of orchestrator.flat_record).
"""
import math

import numpy as np
import pytest

from orchestrator.coupling import ITERATE, PREVIOUS, SAME
from orchestrator.execution import run_scenario
from orchestrator.flat_record import Field, FlatRecord
from orchestrator.log_reader import read_signal
from orchestrator.mcap_log import McapObserver, field_names
from orchestrator.observers import MemoryObserver, PortInfo
from orchestrator.scenario import load_scenario


def _run(tmp_path, algorithm, stop=0.003, overrides=()):
    scenario = load_scenario(stop_time=stop, overrides=[f'coupling.algorithm="{algorithm}"', *overrides])
    memory = MemoryObserver()
    path = tmp_path / f"{algorithm}.mcap"
    run_scenario(scenario, [memory, McapObserver(path)])
    return scenario, memory, path


def _source_series(memory, src, out, timing):
    """What an input of the given timing must hold, from the source output's own history."""
    y = memory.series(src, out)
    if timing == PREVIOUS:  # the output one point earlier; at the initial point the output itself
        return np.concatenate([y[:1], y[:-1]])
    return y


@pytest.mark.parametrize("algorithm", ["implicit", "gauss-seidel", "jacobi"])
def test_input_timing_is_what_the_master_sets_and_every_input_is_rebuilt_from_the_log(tmp_path, built_fmus, algorithm):
    _, memory, path = _run(tmp_path, algorithm)
    timing = memory.info.input_timing
    expected = {"implicit": {SAME, ITERATE}, "gauss-seidel": {SAME, PREVIOUS}, "jacobi": {PREVIOUS}}[algorithm]
    assert set(timing.values()) == expected
    for src, out, dst, inp in memory.info.connections:
        u = memory.series(dst, inp)
        if timing[(dst, inp)] != ITERATE:  # SAME: bit for bit the source's output; PREVIOUS: one point late
            assert np.array_equal(u, _source_series(memory, src, out, timing[(dst, inp)])), (dst, inp)
        t, logged = read_signal(path, f"{dst}.{inp}")
        assert np.array_equal(t, memory.times) and np.array_equal(logged, u), (dst, inp)
    if algorithm == "implicit":  # the iterate x differs from H(x) by at most the tolerance 1 N + 1e-6 |H(x)|
        x, Hx = memory.series("vehicle", "wheel[1].Fz"), memory.series("wheel_rail", "wheel[1].Fz")
        assert 0 < np.max(np.abs(x - Hx)) and np.all(np.abs(x - Hx) <= 1.0 + 1e-6 * np.abs(Hx))


def test_log_every_keeps_the_initial_and_the_last_point(tmp_path, built_fmus, decode_mcap):
    _, memory, path = _run(tmp_path, "implicit", stop=0.0025, overrides=["log.every=10"])  # 25 steps
    t, F = read_signal(path, "wheel_rail.wheel[1].Fz")
    k = [0, 10, 20, 25]
    assert np.allclose(t, memory.times[k]) and np.array_equal(F, memory.series("wheel_rail", "wheel[1].Fz")[k])
    coupling = [r for _, _, _, r in decode_mcap(path, topics=["/cosim/coupling"])]
    assert len(coupling) == 4 and coupling[-1]["nonconverged_steps"] == 0


def test_field_names_carry_units_and_stay_unique():
    ports = [PortInfo("wheel[1].Fz", "", "N"), PortInfo("wheel[1].vz", "", "m/s"), PortInfo("ratio", "", "1"),
             PortInfo("wheel(1).Fz", "", "N"), PortInfo("2nd", "", "")]
    assert field_names(ports) == ["wheel_1_Fz_N", "wheel_1_vz_m_per_s", "ratio", "wheel_1_Fz_N_2", "v_2nd"]


def _protobuf_decode(record: FlatRecord, data: bytes):
    from google.protobuf import descriptor_pb2, descriptor_pool, message_factory

    pool = descriptor_pool.DescriptorPool()
    for f in descriptor_pb2.FileDescriptorSet.FromString(record.schema_data()).file:
        pool.Add(f)
    return message_factory.GetMessageClass(pool.FindMessageTypeByName(record.full_name)).FromString(data)


def test_flat_record_is_a_protobuf_message_of_typed_fields():
    n = 2100  # past 2032 fields the tags are three bytes long
    kinds = ["Real", "Integer", "Boolean"]
    fields = [Field(f"f{k}", kinds[k % 3] if k < 30 else "Real") for k in range(n)]
    record = FlatRecord("railcosim.test.outputs", fields, repeated=("history",))
    rng = np.random.default_rng(1)
    values = rng.normal(size=n) * 1e3
    values[0], values[3], values[33], values[36] = math.nan, -0.0, math.inf, 5e-324
    data = record.encode(values, np.array([1.5, -2.0]))
    msg = _protobuf_decode(record, data)
    for k, f in enumerate(fields):
        got = getattr(msg, f.name)
        if f.type == "Integer":
            assert isinstance(got, int) and got == int(values[k])
        elif f.type == "Boolean":
            assert isinstance(got, bool) and got == (values[k] != 0)
        else:
            assert np.array_equal(np.float64(got), values[k], equal_nan=True) and math.copysign(1, got) == math.copysign(
                1, values[k])
    assert list(msg.history) == [1.5, -2.0]
    flat = FlatRecord("railcosim.test.flat", fields)
    assert np.array_equal(flat.decode_many([flat.encode(values)])[0][30:], values[30:], equal_nan=True)
    assert FlatRecord.from_schema("railcosim.test.flat", flat.schema_data()).template == flat.template


def test_many_records_encode_as_one_at_a_time():
    fields = [Field("a"), Field("n", "Integer"), Field("b", "Boolean"), Field("c")]
    record = FlatRecord("railcosim.test.batch", fields, repeated=("h",))
    rows = np.array([[1.5, 3, 1, -2.0], [math.nan, -7, 0, 5e-324], [0.0, 0, 1, math.inf]])
    series = [[[1.0, 2.0]], [], [[]]]
    expected = [record.encode(row, *s) for row, s in zip(rows, series)]
    assert record.encode_many(rows, series) == expected
