# Set 2 (paper Table I): many more radar objects than camera objects and objects at shared
# azimuths. 88 frames. Ownship creeps north in a cluttered inner harbour: a tier of moored
# ships far ahead to starboard (cameras only), a moored group astern (radar only), and a few
# ships in between, one behind the other on nearly the same bearing.
name: set2
description: "Hard association: radar-heavy, several objects at nearly the same azimuth"
seed: 202
frames: 88
frame_period_s: 1.0
vessel: _vessel.yaml
world:
  clutter_level: 6.0
  chart_error_sigma_m: 8.0
  land:
    - {name: north_shore, height_m: 30.0, polygon_m: [[-4000, 900], [4000, 900], [4000, 4000], [-4000, 4000]]}
    - {name: west_breakwater, height_m: 6.0, polygon_m: [[-900, -1200], [-860, -1200], [-860, 900], [-900, 900]]}
    - {name: east_land, height_m: 22.0, polygon_m: [[1100, -4000], [4000, -4000], [4000, 900], [1300, 900], [1100, 300]]}
    - {name: pier_c, kind: pier, height_m: 3.0, polygon_m: [[-40, -520], [0, -520], [0, -300], [-40, -300]]}
    - {name: south_quay, height_m: 5.0, polygon_m: [[-860, -900], [900, -900], [900, -860], [-860, -860]]}
  buoys:
    - {id: B1, x_m: 120, y_m: -400}
    - {id: B2, x_m: 330, y_m: -120}
    # far buoy (~700 m): small enough that the emulated camera segmentation often misses it
    - {id: B3, x_m: 760, y_m: -260}
  ships:
    # near, on nearly the same bearing from ownship (one behind the other)
    - {id: N1, length_m: 30, beam_m: 8, height_m: 8, waypoints_m: [[430, -60]], heading_deg: 10}
    - {id: N2, length_m: 45, beam_m: 10, height_m: 13, waypoints_m: [[520, 20]], heading_deg: 0}
    # far tier to starboard, beyond radar range
    - {id: F1, length_m: 70, beam_m: 13, height_m: 16, waypoints_m: [[900, 150]], heading_deg: 0}
    - {id: F3, length_m: 90, beam_m: 16, height_m: 20, waypoints_m: [[950, -350]], heading_deg: 5}
    # moored group astern (radar only)
    - {id: R1, length_m: 40, beam_m: 9, height_m: 10, waypoints_m: [[150, -620]], heading_deg: 90}
    - {id: R2, length_m: 50, beam_m: 10, height_m: 12, waypoints_m: [[300, -660]], heading_deg: 95}
    - {id: R3, length_m: 35, beam_m: 8, height_m: 9, waypoints_m: [[420, -570]], heading_deg: 80}
    - {id: R4, length_m: 30, beam_m: 8, height_m: 8, waypoints_m: [[230, -720]], heading_deg: 270}
    - {id: R5, length_m: 25, beam_m: 7, height_m: 7, waypoints_m: [[60, -560]], heading_deg: 120}
    - {id: R6, length_m: 45, beam_m: 10, height_m: 11, waypoints_m: [[520, -480]], heading_deg: 60}
    - {id: R7, length_m: 20, beam_m: 6, height_m: 6, waypoints_m: [[350, -420]], heading_deg: 200}
    - {id: R8, length_m: 38, beam_m: 9, height_m: 10, waypoints_m: [[-30, -620]], heading_deg: 90}
    # traffic
    - {id: M1, length_m: 28, beam_m: 7, height_m: 8, speed_mps: 3.0, waypoints_m: [[380, 600], [380, -700]]}
    - {id: M2, length_m: 35, beam_m: 8, height_m: 9, speed_mps: 4.0, waypoints_m: [[-200, -560], [700, -560]]}
    - {id: M3, length_m: 22, beam_m: 6, height_m: 7, speed_mps: 2.5, waypoints_m: [[-250, -500], [-250, 600]]}
ownship:
  waypoints_m: [[250, -250], [250, 0], [150, 150]]
  speed_mps: 2.0
