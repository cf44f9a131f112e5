# ruff: noqa: E501  (the error strings are kept whole, as recorded)
"""The contour checks of radar objects give the errors they gave before the radar frame
passed its point limit to its objects (the strings below were recorded from that code): the
same messages, locations, order and counts, decoded or validated, with or without a context."""

from __future__ import annotations

from typing import Any

import msgpack
import numpy as np
import pytest
from anytimefusion.errors import SchemaError
from anytimefusion.io.messages import LabelImage, RadarFrameMsg, decode, encode
from anytimefusion.io.messages.limits import Limits
from pydantic import ValidationError


def _obj(k: int, nbytes: int | None = None, pts: Any = None) -> dict[str, Any]:
    b = np.asarray(pts if pts is not None else np.ones((3, 2)), "<f4").tobytes()
    if nbytes is not None:
        b = b[:nbytes]
    return {
        "object_id": k,
        "range_m": 10.0,
        "azimuth_deg": 1.0,
        "area_m2": 3.0,
        "class_id": 2,
        "contour_vessel_f32": b,
    }


CASES = {
    "odd": [_obj(0), _obj(1, nbytes=7)],
    "limit": [_obj(0, pts=np.ones((5, 2))), _obj(1)],
    "nan": [_obj(0), _obj(1, pts=np.array([[np.nan, 1.0]]))],
    "many": [
        _obj(0, nbytes=3),
        _obj(1, pts=np.ones((5, 2))),
        _obj(2, nbytes=9),
        _obj(3, nbytes=1),
        dict(_obj(4), range_m=-1.0),
    ],
    "mixed": [dict(_obj(0), range_m=-1.0), _obj(1, pts=np.array([[np.inf, 1.0]]))],
}

EXPECTED = [
    (
        "odd",
        4096,
        "RadarFrameMsg: objects.1.contour_vessel_f32: Value error, contour has 7 bytes, not a multiple of 8 (2 x float32)",
    ),
    (
        "odd",
        4,
        "RadarFrameMsg: objects.1.contour_vessel_f32: Value error, contour has 7 bytes, not a multiple of 8 (2 x float32)",
    ),
    (
        "odd",
        "mv",
        True,
        1,
        [
            (
                ("objects", 1, "contour_vessel_f32"),
                "Value error, contour has 7 bytes, not a multiple of 8 (2 x float32)",
            )
        ],
    ),
    (
        "odd",
        "mv",
        False,
        1,
        [
            (
                ("objects", 1, "contour_vessel_f32"),
                "Value error, contour has 7 bytes, not a multiple of 8 (2 x float32)",
            )
        ],
    ),
    (
        "limit",
        4,
        "RadarFrameMsg: objects.0.contour_vessel_f32: Value error, contour has 5 points, more than the limit 4",
    ),
    (
        "limit",
        "mv",
        False,
        1,
        [
            (
                ("objects", 0, "contour_vessel_f32"),
                "Value error, contour has 5 points, more than the limit 4",
            )
        ],
    ),
    (
        "nan",
        4096,
        "RadarFrameMsg: <message>: Value error, objects.1: contour holds NaN or infinite coordinates",
    ),
    (
        "nan",
        4,
        "RadarFrameMsg: <message>: Value error, objects.1: contour holds NaN or infinite coordinates",
    ),
    (
        "nan",
        "mv",
        True,
        1,
        [
            (
                ("objects", 1, "contour_vessel_f32"),
                "Value error, contour holds NaN or infinite coordinates",
            )
        ],
    ),
    (
        "nan",
        "mv",
        False,
        1,
        [((), "Value error, objects.1: contour holds NaN or infinite coordinates")],
    ),
    (
        "many",
        4096,
        "RadarFrameMsg: objects.0.contour_vessel_f32: Value error, contour has 3 bytes, not a multiple of 8 (2 x float32); objects.2.contour_vessel_f32: Value error, contour has 9 bytes, not a multiple of 8 (2 x float32); objects.3.contour_vessel_f32: Value error, contour has 1 bytes, not a multiple of 8 (2 x float32); (and 1 more)",
    ),
    (
        "many",
        4,
        "RadarFrameMsg: objects.0.contour_vessel_f32: Value error, contour has 3 bytes, not a multiple of 8 (2 x float32); objects.1.contour_vessel_f32: Value error, contour has 5 points, more than the limit 4; objects.2.contour_vessel_f32: Value error, contour has 9 bytes, not a multiple of 8 (2 x float32); (and 2 more)",
    ),
    (
        "many",
        "mv",
        True,
        4,
        [
            (
                ("objects", 0, "contour_vessel_f32"),
                "Value error, contour has 3 bytes, not a multiple of 8 (2 x float32)",
            ),
            (
                ("objects", 2, "contour_vessel_f32"),
                "Value error, contour has 9 bytes, not a multiple of 8 (2 x float32)",
            ),
            (
                ("objects", 3, "contour_vessel_f32"),
                "Value error, contour has 1 bytes, not a multiple of 8 (2 x float32)",
            ),
            (("objects", 4, "range_m"), "Input should be greater than or equal to 0"),
        ],
    ),
    (
        "many",
        "mv",
        False,
        5,
        [
            (
                ("objects", 0, "contour_vessel_f32"),
                "Value error, contour has 3 bytes, not a multiple of 8 (2 x float32)",
            ),
            (
                ("objects", 1, "contour_vessel_f32"),
                "Value error, contour has 5 points, more than the limit 4",
            ),
            (
                ("objects", 2, "contour_vessel_f32"),
                "Value error, contour has 9 bytes, not a multiple of 8 (2 x float32)",
            ),
            (
                ("objects", 3, "contour_vessel_f32"),
                "Value error, contour has 1 bytes, not a multiple of 8 (2 x float32)",
            ),
            (("objects", 4, "range_m"), "Input should be greater than or equal to 0"),
        ],
    ),
    ("mixed", 4096, "RadarFrameMsg: objects.0.range_m: Input should be greater than or equal to 0"),
    ("mixed", 4, "RadarFrameMsg: objects.0.range_m: Input should be greater than or equal to 0"),
    (
        "mixed",
        "mv",
        True,
        2,
        [
            (("objects", 0, "range_m"), "Input should be greater than or equal to 0"),
            (
                ("objects", 1, "contour_vessel_f32"),
                "Value error, contour holds NaN or infinite coordinates",
            ),
        ],
    ),
    (
        "mixed",
        "mv",
        False,
        1,
        [(("objects", 0, "range_m"), "Input should be greater than or equal to 0")],
    ),
]


def _outcomes() -> list[Any]:
    img = LabelImage.from_array(np.full((4, 6), 2, dtype=np.uint8))
    base = msgpack.unpackb(
        encode(RadarFrameMsg(source="r", stamp_ns=1, image=img, objects=())), raw=False
    )
    out: list[Any] = []
    for name, objs in CASES.items():
        raw = dict(base, objects=objs)
        for lim in (Limits(), Limits(max_contour_points=4)):
            try:
                decode(msgpack.packb(raw, use_bin_type=True), RadarFrameMsg, lim)
            except SchemaError as e:
                out.append((name, lim.max_contour_points, str(e)))
        for ctx in (None, {"limits": Limits(max_contour_points=4)}):
            try:
                RadarFrameMsg.model_validate(dict(raw, image=img), context=ctx, by_alias=True)
            except ValidationError as e:
                errors = [(x["loc"], x["msg"]) for x in e.errors()]
                out.append((name, "mv", ctx is None, e.error_count(), errors))
    return out


@pytest.mark.parametrize("k", range(len(EXPECTED)))
def test_contour_errors_are_as_recorded(k: int) -> None:
    assert _outcomes()[k] == EXPECTED[k]


def test_as_many_outcomes_as_recorded() -> None:
    assert len(_outcomes()) == len(EXPECTED)
