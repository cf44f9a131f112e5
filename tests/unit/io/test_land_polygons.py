"""A chart's land polygons are checked where the chart is read: a bad one is rejected with its
index and the reason, never used."""

from __future__ import annotations

import json

import numpy as np
import pytest
from anytimefusion.errors import InvalidInput, RecordingError, SchemaError
from anytimefusion.io import recording
from anytimefusion.io.chart import check_land_polygons
from anytimefusion.io.messages import convert, decode, encode
from anytimefusion.io.messages.models import ChartMsg
from anytimefusion.method.frames import Chart, ChartBuoy

SQUARE = [[0.0, 0.0], [10.0, 0.0], [10.0, 10.0], [0.0, 10.0]]
BOW_TIE = [[0.0, 0.0], [10.0, 10.0], [10.0, 0.0], [0.0, 10.0]]


def test_valid_polygons_pass_in_either_direction_closed_or_not():
    check_land_polygons([np.array(SQUARE), np.array(SQUARE[::-1] + [SQUARE[-1]])])


@pytest.mark.parametrize(
    ("vertices", "reason"),
    [
        (BOW_TIE, "land polygon 1 is not valid: Self-intersection[5 5]"),
        ([[0.0, 0.0], [1.0, 1.0]], "land polygon 1 is not valid: fewer than 3 vertices"),
        ([[0.0, 0.0], [1.0, 1.0], [0.0, 0.0]], "land polygon 1 is not valid: fewer than 3"),
        ([[0.0, 0.0], [1.0, 1.0], [2.0, 2.0]], "land polygon 1 is not valid: Self-intersection"),
        (np.zeros((0, 2)), "land polygon 1 is not valid: fewer than 3 vertices"),
    ],
)
def test_bad_polygon_is_rejected_with_its_index_and_reason(vertices, reason):
    with pytest.raises(InvalidInput, match=reason.replace("[", r"\[").replace("]", r"\]")):
        check_land_polygons([np.array(SQUARE), np.array(vertices)])


def test_chart_msg_with_a_self_intersecting_polygon_is_a_schema_error():
    msg = ChartMsg(
        source="ingest",
        stamp_ns=1,
        buoys=(),
        land_polygons_map=(tuple(map(tuple, SQUARE)), tuple(map(tuple, BOW_TIE))),
    )
    received = decode(encode(msg), ChartMsg)  # the bytes are well formed ...
    with pytest.raises(SchemaError, match=r"land polygon 1 is not valid: Self-intersection"):
        convert.chart_from_msg(received)  # ... but the chart is not used


def test_recording_with_a_self_intersecting_polygon_is_rejected():
    chart = Chart((ChartBuoy("b1", 1.0, 2.0),), (np.array(SQUARE),))
    good = recording.chart_to_dict(chart)
    assert recording.chart_from_dict(json.loads(json.dumps(good))).buoys == chart.buoys
    bad = dict(good, land_polygons_map=[SQUARE, SQUARE, BOW_TIE])
    with pytest.raises(
        RecordingError,
        match=r"manifest: land_polygons_map: land polygon 2 is not valid: Self-intersection",
    ):
        recording.chart_from_dict(bad, "manifest")
