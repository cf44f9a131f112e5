"""The end-to-end figures: from ingest's put of the bundle (its Zenoh timestamp) to the tracks
arriving here, and the figure from the bundle's own arrival here beside it."""

from __future__ import annotations

from anytimefusion.bench.suite import flatten
from anytimefusion.bench.timing import percentiles_ms
from anytimefusion.commands.bench import _Arrivals


def _arrivals() -> _Arrivals:
    arr = _Arrivals.__new__(_Arrivals)  # no session: the callbacks' records only
    arr.frame, arr.fused, arr.tracks = {}, {}, {}
    arr.frame_put_ns, arr.frame_wall_ns, arr.tracks_wall_ns = {}, {}, {}
    return arr


def test_latency_from_the_put_does_not_read_short_when_the_bundle_callback_runs_late() -> None:
    """Frame 2's callback here ran after its tracks (both waited for this process): counted
    from the bundle's arrival here it reads negative, from ingest's put it is what it was."""
    arr = _arrivals()
    for k, (frame_in_ms, tracks_ms) in enumerate([(0.8, 3.1), (0.9, 3.3), (3.6, 3.2)]):
        stamp, put = 1000 + k, 10**18 + k * 2 * 10**8
        arr.frame_put_ns[stamp] = put
        arr.frame_wall_ns[stamp] = put + int(frame_in_ms * 1e6)
        arr.tracks_wall_ns[stamp] = put + int(tracks_ms * 1e6)
        arr.frame[stamp] = frame_in_ms / 1e3
        arr.tracks[stamp] = tracks_ms / 1e3
    from_put, frame_in = arr.from_put_ms()
    assert [round(v, 3) for v in from_put] == [3.1, 3.3, 3.2]
    assert [round(v, 3) for v in frame_in] == [0.8, 0.9, 3.6]
    assert min(arr.latencies_ms(arr.tracks)) < 0.0  # the figure from the arrival here
    assert arr.from_put_ms(skip=1)[0] == from_put[1:]


def test_the_headline_is_the_put_based_figure_when_the_run_has_it() -> None:
    lat = percentiles_ms([2.0, 2.2, 2.4])
    put = percentiles_ms([3.0, 3.2, 3.4])
    e2e = {
        "frames": 3,
        "latency_tracks_ms": lat,
        "latency_fused_ms": lat,
        "latency_tracks_from_put_ms": put,
        "latency_tracks_from_put_ms_all_frames": put,
        "latency_frame_in_ms": percentiles_ms([0.8, 1.0, 1.2]),
        "rss_mb": {},
        "rss_mb_system_peak": 0.0,
    }
    flat = flatten({"e2e": e2e})
    assert flat["e2e_ms_p50"] == put["p50"] and flat["e2e_ms_p99"] == put["p99"]
    assert flat["e2e_sub_ms_p50"] == lat["p50"] and flat["e2e_frame_in_ms_p50"] == 1.0
    del e2e["latency_tracks_from_put_ms"]  # an older run's JSON: its own figure
    assert flatten({"e2e": e2e})["e2e_ms_p50"] == lat["p50"]


def test_the_baselines_of_the_cpu_request_and_the_layout_sit_beside_the_headline() -> None:
    from anytimefusion.bench.suite import _cpu_request_lines

    put, none, unpinned = (percentiles_ms(v) for v in ([2.0, 2.2], [2.6, 2.8], [3.0, 3.2]))
    e2e = {
        "frames": 2,
        "latency_tracks_ms": put,
        "latency_fused_ms": put,
        "latency_tracks_from_put_ms": put,
        "latency_frame_in_ms": put,
        "latency_cpu_latency_us": 0,
        "latency_no_cpu_request_tracks_from_put_ms": none,
        "latency_unpinned_tracks_from_put_ms": unpinned,
        "rss_mb": {},
        "rss_mb_system_peak": 0.0,
    }
    flat = flatten({"e2e": e2e})
    assert flat["e2e_ms_p50"] == 2.1 and flat["e2e_cpu_latency_us"] == 0
    assert flat["e2e_no_cpu_request_ms_p50"] == 2.7 and flat["e2e_unpinned_ms_p50"] == 3.1
    assert flat["e2e_cpu_request_ratio_p50"] == 2.1 / 2.7
    assert flat["e2e_layout_ratio_p50"] == 2.1 / 3.1
    held, layout = _cpu_request_lines(flat)
    assert "request of 0 us" in held and "2.70 ms (0.78x" in held
    assert "3.10 ms (0.68x" in layout
    # a run whose fusion could not hold the request, without the layout: said so
    e2e["latency_cpu_latency_us"] = -1
    del e2e["latency_unpinned_tracks_from_put_ms"], e2e["latency_no_cpu_request_tracks_from_put_ms"]
    held, layout = _cpu_request_lines(flatten({"e2e": e2e}))
    assert "no CPU wake-up latency request" in held and "no CPU layout" in layout
