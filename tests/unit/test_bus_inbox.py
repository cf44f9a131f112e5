"""The service inbox's serving order: channels in declaration order, and a ``yields`` channel
(fusion's frames, declared before the models) does not starve the channels after it."""

from __future__ import annotations

from anytimefusion.runtime.bus import Inbox


def _inbox() -> Inbox:
    inbox = Inbox()
    inbox.channel("sensors", "fifo", 10)
    inbox.channel("frame", "ring", 1, yields=True)
    inbox.channel("model", "fifo", 100)
    return inbox


def test_channels_are_served_in_declaration_order() -> None:
    inbox = Inbox()
    inbox.channel("a", "fifo", 10)
    inbox.channel("b", "fifo", 10)
    inbox.push("b", 1)
    inbox.push("a", 2)
    inbox.push("b", 3)
    assert [inbox.get(0.0) for _ in range(4)] == [("a", 2), ("b", 1), ("b", 3), None]


def test_a_frame_goes_before_a_model_that_came_with_it() -> None:
    inbox = _inbox()
    inbox.push("model", "m0")
    inbox.push("frame", "f0")
    assert inbox.get(0.0) == ("frame", "f0")
    assert inbox.get(0.0) == ("model", "m0")
    assert inbox.get(0.0) is None


def test_a_continuous_frame_stream_does_not_starve_the_models() -> None:
    """Each frame's handling sees the next frame and a model arrive: the model held when the
    frame is done goes before the next frame (it used to wait for the stream to stop)."""
    inbox = _inbox()
    inbox.push("frame", "f0")
    served = []
    for _ in range(5):
        got = inbox.get(0.0)
        assert got is not None
        served.append(got)
        if got[0] == "frame":  # arrive while the frame is handled
            k = int(got[1][1:]) + 1
            inbox.push("frame", f"f{k}")
            inbox.push("model", f"m{k}")
    assert served == [
        ("frame", "f0"),
        ("model", "m1"),
        ("frame", "f1"),
        ("model", "m2"),
        ("frame", "f2"),
    ]


def test_owed_items_are_those_held_when_the_frame_is_done() -> None:
    """Items that arrive while the owed ones are served wait for the next frame; a burst held
    at the end of a frame is served whole, in declaration order."""
    inbox = _inbox()
    inbox.push("frame", "f0")
    assert inbox.get(0.0) == ("frame", "f0")
    inbox.push("model", "m0")
    inbox.push("model", "m1")
    inbox.push("sensors", "s0")
    inbox.push("frame", "f1")
    assert inbox.get(0.0) == ("sensors", "s0")
    inbox.push("model", "m2")  # after the count: not owed
    assert inbox.get(0.0) == ("model", "m0")
    assert inbox.get(0.0) == ("model", "m1")
    assert inbox.get(0.0) == ("frame", "f1")
    assert inbox.get(0.0) == ("model", "m2")
    assert inbox.get(0.0) is None
