"""Tracker: confirmed tracks' priority over their surroundings (``init_exclusion_m``) and held
tracks assigned before coasting ones (``coasting_last``)."""

from anytimefusion.method.tracking import TrackerParams
from track_world import run


def test_split_return_beside_a_confirmed_track_starts_no_new_track():
    # a long ship at (300, 400): its plot, then from scan 6 a second return 25 m along it
    scans = [[(300.0, 400.0)] for _ in range(6)] + [[(300.0, 400.0), (315.0, 420.0)]] * 6
    base = TrackerParams(report_tentative=True, gate_d2=4.0)
    ids_off = {t.track_id for tr in run(scans, base)[1] for t in tr}
    on = TrackerParams(report_tentative=True, gate_d2=4.0, init_exclusion_m=30.0)
    ids_on = {t.track_id for tr in run(scans, on)[1] for t in tr}
    assert len(ids_off) == 2
    assert ids_on == {1}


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
