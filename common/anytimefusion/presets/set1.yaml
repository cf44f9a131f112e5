# Set 1 (paper Table I): the easy set. 223 frames, camera and radar object counts about
# balanced, few objects at shared azimuths. Ownship crosses the basin at 3 m/s.
name: set1
description: "Easy: balanced camera and radar objects, little azimuth ambiguity"
seed: 101
frames: 223
frame_period_s: 1.0
vessel: _vessel.yaml
world: _port.yaml
ownship:
  waypoints_m: [[-420, -380], [-150, -120], [60, 40], [330, 60]]
  speed_mps: 3.0
