"""Every decoder under a fuzz campaign: zero crashes, every rejection with a reason."""

from __future__ import annotations

import random

import pytest
from anytimefusion.io.messages import MESSAGE_TYPES
from fuzz_codec import fuzz_decoder


def _check(per_kind: int, seed: int) -> None:
    rng = random.Random(seed)
    tallies = [fuzz_decoder(cls, per_kind, rng) for cls in MESSAGE_TYPES]
    print()
    for t in tallies:
        print("  " + t.row())
    for t in tallies:
        assert t.crashes == [], (t.kind, t.crashes[:5])
        assert t.empty_reasons == 0
        assert t.tried == per_kind == t.accepted + t.rejected


def test_fuzz_every_decoder_few_hundred() -> None:
    _check(400, seed=1)


@pytest.mark.slow
def test_fuzz_every_decoder_ten_thousand() -> None:
    _check(10_000, seed=2)
