"""FramePace: the next frame is foreseen only for a paced stream, at the last + the median gap."""

from __future__ import annotations

import pytest
from hypothesis import given
from hypothesis import strategies as st

from services.fusion.prewarm import FramePace


def _fed(times: list[float], **kw: float) -> FramePace:
    pace = FramePace(**kw)  # type: ignore[arg-type]
    for t in times:
        pace.arrived(t)
    return pace


def test_a_paced_stream_is_foreseen_after_a_full_window() -> None:
    times = [10.0 + 0.2 * k for k in range(9)]
    assert _fed(times[:8]).next_due() is None  # 7 gaps: not yet
    due = _fed(times).next_due()
    assert due == pytest.approx(times[-1] + 0.2)


def test_jitter_within_tolerance_is_foreseen_at_the_median_gap() -> None:
    gaps = [0.200, 0.205, 0.195, 0.201, 0.199, 0.210, 0.190, 0.202]
    times = [0.0]
    for g in gaps:
        times.append(times[-1] + g)
    due = _fed(times).next_due()
    assert due == pytest.approx(times[-1] + sorted(gaps)[4])


@pytest.mark.parametrize(
    "gaps",
    [
        [0.2] * 7 + [0.4],  # a dropped frame
        [0.2] * 7 + [0.05],  # an early one
        [0.2, 0.3] * 4,  # irregular
        [0.02] * 8,  # faster than min_gap_s: a replay at full speed
        [120.0] * 8,  # slower than max_gap_s
    ],
)
def test_streams_that_are_not_paced_are_not_foreseen(gaps: list[float]) -> None:
    times = [0.0]
    for g in gaps:
        times.append(times[-1] + g)
    assert _fed(times).next_due() is None


def test_a_dropped_frame_is_forgotten_once_a_window_of_regular_gaps_follows() -> None:
    times = [0.2 * k for k in range(9)] + [2.0]  # the frame at 1.8 s never came
    pace = _fed(times)
    for k in range(1, 8):
        pace.arrived(2.0 + 0.2 * k)
        assert pace.next_due() is None
    pace.arrived(2.0 + 0.2 * 8)
    assert pace.next_due() == pytest.approx(2.0 + 0.2 * 9)


def test_time_not_advancing_starts_again() -> None:
    pace = _fed([0.2 * k for k in range(9)])
    assert pace.next_due() is not None
    pace.arrived(0.5)  # before the last one (a clock reset): the history goes
    assert pace.next_due() is None
    pace = _fed([0.2 * k for k in range(9)] + [1.6])  # the same time again
    assert pace.next_due() is None


@pytest.mark.parametrize(
    "kw", [{"window": 0}, {"tolerance": 1.0}, {"tolerance": -0.1}, {"min_gap_s": 0.0}]
)
def test_bad_settings_are_refused(kw: dict[str, float]) -> None:
    with pytest.raises(ValueError):
        FramePace(**kw)  # type: ignore[arg-type]


@given(
    start=st.floats(0.0, 1e6),
    gap=st.floats(0.05, 60.0),
    jitter=st.lists(st.floats(-0.09, 0.09), min_size=8, max_size=8),
)
def test_within_tolerance_the_foreseen_time_is_one_of_the_gaps_after_the_last(
    start: float, gap: float, jitter: list[float]
) -> None:
    times = [start]
    for j in jitter:
        times.append(times[-1] + gap * (1.0 + j))
    gaps = [b - a for a, b in zip(times, times[1:], strict=False)]
    due = _fed(times).next_due()
    median = sorted(gaps)[4]
    if 0.05 <= median <= 60.0 and all(abs(g - median) <= 0.1 * median for g in gaps):
        assert due == times[-1] + median
    else:
        assert due is None
