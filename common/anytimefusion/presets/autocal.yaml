# Auto-calibration run (paper Fig. 6, Stage II): ownship circles inside a field of charted
# buoys, first tightly clockwise, then wider anticlockwise, so the buoys sweep across the full
# width of every camera while the radar sees them too. Light clutter, no traffic.
name: autocal
description: "Stage II calibration run: buoys sweep every camera's full width"
seed: 404
frames: 420
frame_period_s: 1.0
vessel: _vessel.yaml
world:
  base: _port.yaml
  clutter_level: 0.5
  chart_error_sigma_m: 6.0
  buoys:
    - {id: K1, x_m: -150, y_m: 120, diameter_m: 2.5, height_m: 4.0}
    - {id: K2, x_m: 40, y_m: 190, diameter_m: 2.5, height_m: 4.0}
    - {id: K3, x_m: 190, y_m: 90, diameter_m: 2.5, height_m: 4.0}
    - {id: K4, x_m: 200, y_m: -110, diameter_m: 2.5, height_m: 4.0}
    - {id: K5, x_m: 60, y_m: -200, diameter_m: 2.5, height_m: 4.0}
    - {id: K6, x_m: -130, y_m: -150, diameter_m: 2.5, height_m: 4.0}
    - {id: K7, x_m: -210, y_m: -10, diameter_m: 2.5, height_m: 4.0}
    - {id: K8, x_m: -40, y_m: 260, diameter_m: 2.5, height_m: 4.0}
  ships:
    - {id: S1, length_m: 60, beam_m: 11, height_m: 14, waypoints_m: [[-560, 520]], heading_deg: 70}
    - {id: S3, length_m: 120, beam_m: 20, height_m: 25, waypoints_m: [[900, -900]], heading_deg: 30}
ownship:
  waypoints_m: [[0, -70], [-27, -65], [-49, -49], [-65, -27], [-70, 0], [-65, 27], [-49, 49], [-27, 65], [0, 70], [27, 65], [49, 49], [65, 27], [70, 0], [65, -27], [49, -49], [27, -65], [20, 95], [-24, 86], [-61, 61], [-86, 24], [-95, -20], [-86, -64], [-61, -101], [-24, -126], [20, -135], [64, -126], [101, -101], [126, -64], [135, -20], [126, 24], [101, 61], [64, 86], [20, 95]]
  speed_mps: 2.5
