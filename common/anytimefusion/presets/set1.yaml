# Set 1 (paper Table I): the easy set. 223 frames, camera and radar object counts about
# balanced, few objects at shared azimuths. Ownship crosses the basin at 3 m/s.
name: set1
description: "Easy: balanced camera and radar objects, little azimuth ambiguity"
seed: 101
frames: 223
frame_period_s: 1.0
vessel: _vessel.yaml
world:
  base: _port.yaml
  clutter_level: 0.4
  buoys:
    - {id: B1, x_m: -120, y_m: 160}
    - {id: B2, x_m: 120, y_m: 300}
    - {id: B3, x_m: 320, y_m: -110}
    - {id: B4, x_m: -360, y_m: 120}
    - {id: B5, x_m: 420, y_m: 380}
  ships:
    - {id: S1, length_m: 60, beam_m: 11, height_m: 14, waypoints_m: [[-560, 520]], heading_deg: 70}
    - {id: S2, length_m: 32, beam_m: 8, height_m: 9, waypoints_m: [[-650, -262]], heading_deg: 90}
    - {id: S3, length_m: 120, beam_m: 20, height_m: 25, waypoints_m: [[900, -900]], heading_deg: 30}
    - {id: S4, length_m: 90, beam_m: 15, height_m: 20, waypoints_m: [[-300, 820]], heading_deg: 95}
    - {id: S5, length_m: 25, beam_m: 7, height_m: 8, speed_mps: 4.0, waypoints_m: [[-1500, 180], [600, 250]]}
    - {id: S7, length_m: 80, beam_m: 14, height_m: 18, waypoints_m: [[700, -300]], heading_deg: 160}
    # a small dinghy (2 m, under the cameras' detection size beyond ~150 m) working its way
    # behind buoy B1 on B1's bearing from ownship: the radar sees both, the cameras only B1
    - {id: K1, length_m: 2.0, beam_m: 1.0, height_m: 1.0, speed_mps: 1.5, waypoints_m: [[30.0, 430.0], [-105.0, 300.0], [-210.0, 220.0], [-280.0, 90.0]]}
    - {id: S6, length_m: 40, beam_m: 9, height_m: 10, speed_mps: 3.0, waypoints_m: [[-800, 620], [900, 620]]}
ownship:
  waypoints_m: [[-420, -380], [-150, -120], [60, 40], [200, 300]]
  speed_mps: 3.0
