"""The trial recorder (columns of the one trace schema, truncation, quality)."""

import math
import pickle

import numpy as np
import pytest

from backend.control.telemetry import RECORD_BATCH, TrialRecorder
from backend.hardware.device import LinkCounters
from backend.model.trace import QUALITY_KEYS, TRACE_DTYPES


def test_recorder_keeps_rows_then_truncates() -> None:
    recorder = TrialRecorder("k", capacity=3)
    for i in range(5):
        recorder.append(i * 0.001, 0.1 * i, 1.0, 0.01, 0.5, 0.4, 0.2, i % 2, 7)
    recording = recorder.recording()
    assert recording.truncated and len(recording) == 3
    assert tuple(recording.columns) == tuple(TRACE_DTYPES)
    np.testing.assert_allclose(recording.columns["phi"], [0.0, 0.1, 0.2])
    np.testing.assert_allclose(recording.columns["torque_commanded"], [0.4] * 3)
    assert recording.columns["phase"].tolist() == [0, 1, 0]
    assert all(recording.columns[n].dtype == d for n, d in TRACE_DTYPES.items())


def test_a_recording_crosses_a_pickle_with_every_field() -> None:
    """The controller process sends recordings through a pipe (pickled), compiled or not."""
    recorder = TrialRecorder("k", capacity=3, renderer="device", render_rate_hz=4000.0)
    for i in range(2):
        recorder.append(i * 0.001, 0.1 * i, 1.0, 0.01, 0.5, 0.4, 0.2, i % 2, 7)
    recording = recorder.recording()
    back = pickle.loads(pickle.dumps(recording))
    assert type(back) is type(recording)
    assert (back.trial_key, back.truncated, back.renderer, back.render_rate_hz) == (
        "k", False, "device", 4000.0,
    )  # fmt: skip
    assert dict(back.quality) == dict(recording.quality) and back.quality
    assert list(back.columns) == list(recording.columns)
    for name, column in recording.columns.items():
        assert back.columns[name].dtype == column.dtype
        assert back.columns[name].tobytes() == column.tobytes()


def test_quality_counts_new_samples_gaps_saturation_and_the_link() -> None:
    recorder = TrialRecorder("k", capacity=100, min_new_sample_fraction=0.9)
    recorder.link_start = LinkCounters(bad_frames=5, crc_errors=2)
    new = [True, True, False, False, False, True, True, False, True, True]  # 3 ms gap at 5
    for i, fresh in enumerate(new):
        recorder.count(i * 0.001, fresh, saturated=i in (3, 4))
    quality = recorder.recording(LinkCounters(bad_frames=12, crc_errors=3)).quality
    assert tuple(quality) == QUALITY_KEYS
    assert quality["ticks"] == 10.0
    assert quality["new_sample_fraction"] == pytest.approx(0.6)
    assert quality["longest_gap_ms"] == pytest.approx(4.0)
    assert quality["bad_frames"] == 7.0 and quality["crc_errors"] == 1.0
    assert quality["saturated_ticks"] == 2.0
    assert quality["degraded"] == 1.0


def test_a_clean_trial_is_not_degraded() -> None:
    recorder = TrialRecorder("k", capacity=10, min_new_sample_fraction=0.9)
    for i in range(10):
        recorder.count(i * 0.001, True, saturated=False)
    quality = recorder.recording().quality
    assert quality["degraded"] == 0.0 and quality["new_sample_fraction"] == 1.0
    assert quality["longest_gap_ms"] == pytest.approx(1.0)


def test_packed_rows_reach_the_columns_bit_for_bit() -> None:
    """Rows packed one by one come back as the columns, bit for bit: component torques on some
    rows only (0 on the others), −0.0, NaN, ±inf, the extremes of a float64, the largest flags
    word and both phases; through append and through row."""
    n = 1217
    recorder = TrialRecorder("k", capacity=n + 5, component_columns=("torque_a", "torque_b"))
    rng = np.random.default_rng(3)
    specials = [-0.0, math.nan, math.inf, -math.inf, 5e-324, 1.7976931348623157e308]
    expected: list[tuple[float | int, ...]] = []
    for i in range(n):
        values = rng.standard_normal(7).tolist()
        values[i % 7] = specials[i % len(specials)]
        row = (*values, i % 2, (1 << 32) - 1 if i % 5 == 0 else i)
        torques = (float(i), -float(i)) if i % 3 else ()
        if i % 2:
            recorder.row(row, torques)
        else:
            recorder.append(*row, torques=torques)  # type: ignore[arg-type]
        expected.append(row + (torques or (0.0, 0.0)))
    recording = recorder.recording()
    assert len(recording) == n and not recording.truncated
    names = (*TRACE_DTYPES, "torque_a", "torque_b")
    for j, name in enumerate(names):
        dtype = TRACE_DTYPES.get(name, np.float64)
        want = np.array([row[j] for row in expected], dtype=dtype)
        assert recording.columns[name].tobytes() == want.tobytes(), name


def test_a_row_with_the_wrong_number_of_component_torques_is_refused() -> None:
    recorder = TrialRecorder("k", capacity=10, component_columns=("torque_a",))
    with pytest.raises(ValueError, match="2 component torques for 1 columns"):
        recorder.row((0.0,) * 7 + (0, 0), (1.0, 2.0))


@pytest.mark.parametrize("components", [(), ("torque_a", "torque_b")])
def test_queued_ticks_give_what_counting_and_packing_each_tick_gives(
    components: tuple[str, ...],
) -> None:
    """record() queues ticks and packs and counts them in batches: the columns (bit for bit),
    the quality, the truncation and, at every tick, the recorded time equal those of count()
    then row() each tick, across batches and past the capacity (with gaps between new samples,
    saturated ticks, NaN and rows without component torques)."""
    capacity = 3 * RECORD_BATCH + 17
    queued = TrialRecorder("k", capacity, component_columns=components)
    direct = TrialRecorder("k", capacity, component_columns=components)
    rng = np.random.default_rng(8)
    now = 50.0
    for i in range(capacity + RECORD_BATCH + 5):
        now += 0.05 if i == RECORD_BATCH else 0.001 if i % 41 else 0.0137  # (the longest gap
        # spans the first two batches)
        new_sample, saturated = bool(i % 7), i % 13 == 0
        values = (now - 49.0, *rng.standard_normal(6).tolist(), i % 2, i * 977 % (1 << 32))
        if i == 100:
            values = (values[0], math.nan, *values[2:])
        torques = tuple(rng.standard_normal(len(components)).tolist()) if i % 5 else ()
        queued.record((*values, now, new_sample, saturated), torques)
        direct.count(now, new_sample, saturated)
        direct.row(values, torques)
        assert queued.recorded_seconds() == direct.recorded_seconds(), i
    a, b = queued.recording(), direct.recording()
    assert a.truncated and b.truncated and len(a) == len(b) == capacity
    assert list(a.columns) == list(b.columns)
    for name, column in b.columns.items():
        assert a.columns[name].tobytes() == column.tobytes(), name
    assert a.quality == b.quality and a.quality["saturated_ticks"] > 0


def test_a_queued_tick_with_the_wrong_number_of_component_torques_is_refused() -> None:
    recorder = TrialRecorder("k", capacity=10, component_columns=("torque_a",))
    with pytest.raises(ValueError, match="2 component torques for 1 columns"):
        recorder.record((0.0,) * 7 + (0, 0) + (0.0, True, False), (1.0, 2.0))
