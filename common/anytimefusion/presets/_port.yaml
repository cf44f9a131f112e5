# The simulated port (loosely shaped like a harbour basin): map frame, x east, y north, metres.
clutter_level: 1.0
chart_error_sigma_m: 8.0
land:
  - {name: north_shore, height_m: 30.0, polygon_m: [[-4000, 900], [4000, 900], [4000, 4000], [-4000, 4000]]}
  - {name: west_breakwater, height_m: 6.0, polygon_m: [[-900, -700], [-860, -700], [-860, 900], [-900, 900]]}
  - {name: pier_a, kind: pier, height_m: 3.0, polygon_m: [[160, 420], [200, 420], [200, 900], [160, 900]]}
  - {name: pier_b, kind: pier, height_m: 3.0, polygon_m: [[-860, -250], [-560, -250], [-560, -215], [-860, -215]]}
  - {name: east_land, height_m: 22.0, polygon_m: [[1100, -4000], [4000, -4000], [4000, 900], [1300, 900], [1100, 300]]}
