"""Tracker: held tracks are assigned before coasting ones (``coasting_last``)."""

from anytimefusion.method.tracking import TrackerParams
from track_world import run


def _held_and_coasting_scans():
    # A holds at (500, 0); B runs along y = 20 and is missed from scan 9, so it coasts; at
    # scan 10 A's plot falls at (510, 20): where B is predicted, inside A's gate too.
    scans = []
    for k in range(12):
        if k < 9:
            scans.append([(500.0, 0.0), (410.0 + 10.0 * k, 20.0)])
        elif k == 10:
            scans.append([(510.0, 20.0)])
        else:
            scans.append([(500.0, 0.0)])
    return scans


def test_coasting_track_does_not_take_the_plot_of_a_held_neighbour():
    scans = _held_and_coasting_scans()
    for coasting_last, sensors in ((False, "none"), (True, "radar_only")):
        p = TrackerParams(coasting_last=coasting_last, gate_d2=30.0, accel_psd_m2ps3=0.01)
        out = run(scans, p)[1]
        a_id = next(t.track_id for t in out[8] if t.y_m < 10.0)
        a = [t for t in out[10] if t.track_id == a_id]
        assert a and a[0].sensors == sensors
