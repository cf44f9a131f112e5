# Set 3 (paper Table I): many small objects. 127 frames. Ownship follows a buoyed channel at
# 2.5 m/s; two small boats (under 5 m) cross it; two big ships lie at anchor far off.
name: set3
description: "Small objects: buoys and small boats, often missed by both sensors"
seed: 303
frames: 127
frame_period_s: 1.0
vessel: _vessel.yaml
world:
  base: _port.yaml
  clutter_level: 2.2
  land:   # the port, plus a short jetty on the channel's west side, next to buoy C3
    - {name: north_shore, height_m: 30.0, polygon_m: [[-4000, 900], [4000, 900], [4000, 4000], [-4000, 4000]]}
    - {name: west_breakwater, height_m: 6.0, polygon_m: [[-900, -700], [-860, -700], [-860, 900], [-900, 900]]}
    - {name: pier_a, kind: pier, height_m: 3.0, polygon_m: [[160, 420], [200, 420], [200, 900], [160, 900]]}
    - {name: pier_b, kind: pier, height_m: 3.0, polygon_m: [[-860, -250], [-560, -250], [-560, -215], [-860, -215]]}
    - {name: east_land, height_m: 22.0, polygon_m: [[1100, -4000], [4000, -4000], [4000, 900], [1300, 900], [1100, 300]]}
    - {name: jetty, kind: pier, height_m: 2.5, polygon_m: [[-300, 185], [-112, 185], [-112, 215], [-300, 215]]}
  buoys:
    - {id: C1, x_m: -70, y_m: -150, diameter_m: 2.5, height_m: 4.0}
    - {id: C2, x_m: 80, y_m: -40, diameter_m: 2.5, height_m: 4.0}
    - {id: C3, x_m: -90, y_m: 200, diameter_m: 2.0, height_m: 3.5}
    - {id: C4, x_m: 100, y_m: 380, diameter_m: 2.0, height_m: 3.5}
  ships:
    - {id: D1, length_m: 4.5, beam_m: 2.0, height_m: 1.6, speed_mps: 2.0, waypoints_m: [[-300, 160], [300, 260]]}
    - {id: D2, length_m: 4.0, beam_m: 1.8, height_m: 1.5, speed_mps: 1.5, waypoints_m: [[260, 400], [-220, 80]]}
    # a small dinghy beyond buoy C2 on C2's bearing from ownship (about 2.2x C2's range):
    # radar-only, it sits at the buoy's azimuth
    - {id: K1, length_m: 2.0, beam_m: 1.0, height_m: 1.0, speed_mps: 3.0, waypoints_m: [[176.0, 212.0], [176.0, -160.0], [140.0, -448.0]]}
    - {id: F1, length_m: 80, beam_m: 14, height_m: 18, waypoints_m: [[-620, 700]], heading_deg: 80}
    - {id: F2, length_m: 60, beam_m: 12, height_m: 15, waypoints_m: [[650, 620]], heading_deg: 120}
ownship:
  waypoints_m: [[0, -250], [0, 60], [30, 300]]
  speed_mps: 2.5
