# The simulated port (loosely shaped like a harbour basin): map frame, x east, y north, metres.
clutter_level: 1.0
chart_error_sigma_m: 8.0
land:
  - {name: north_shore, height_m: 30.0, polygon_m: [[-4000, 900], [4000, 900], [4000, 4000], [-4000, 4000]]}
  - {name: west_breakwater, height_m: 6.0, polygon_m: [[-900, -700], [-860, -700], [-860, 900], [-900, 900]]}
  - {name: pier_a, kind: pier, height_m: 3.0, polygon_m: [[180, 620], [220, 620], [220, 900], [180, 900]]}
  - {name: east_land, height_m: 22.0, polygon_m: [[1100, -4000], [4000, -4000], [4000, 900], [1300, 900], [1100, 300]]}
buoys:
  - {id: B1, x_m: -120, y_m: 160}
  - {id: B2, x_m: 120, y_m: 300}
  - {id: B3, x_m: 320, y_m: -110}
  - {id: B4, x_m: -360, y_m: 120}
  - {id: B5, x_m: 420, y_m: 380}
ships:
  - {id: S1, length_m: 60, beam_m: 11, height_m: 14, waypoints_m: [[-560, 520]], heading_deg: 70}
  - {id: S2, length_m: 32, beam_m: 8, height_m: 9, waypoints_m: [[245, 700]], heading_deg: 0}
  - {id: S3, length_m: 120, beam_m: 20, height_m: 25, waypoints_m: [[900, -900]], heading_deg: 30}
  - {id: S4, length_m: 90, beam_m: 15, height_m: 20, waypoints_m: [[-300, 820]], heading_deg: 95}
  - {id: S5, length_m: 25, beam_m: 7, height_m: 8, speed_mps: 4.0, waypoints_m: [[-600, 200], [600, 250]]}
  - {id: S6, length_m: 40, beam_m: 9, height_m: 10, speed_mps: 3.0, waypoints_m: [[800, 600], [-200, -600]]}
