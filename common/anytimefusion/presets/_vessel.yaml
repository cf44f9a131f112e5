# The simulated survey vessel shared by every preset (same cameras, same true mounting), so a
# model calibrated on `autocal` applies to set1-set3. A ~20 m patrol boat, cameras and radar
# on the mast. Values marked "true" are unknown to the algorithm; "nominal" is what it is told.
name: ownship
ref_lat_deg: 35.50
ref_lon_deg: 129.39
cameras:
  - name: left
    width: 960
    height: 540
    position_m: [2.0, -0.4, 6.0]          # fwd, stbd, height above the waterline
    true_lens:                            # OpenCV fisheye, monotonic over the whole FOV
      model: fisheye
      hfov_deg: 132.0
      dist: [0.20, 0.01, 0.0, 0.0]
      cx_offset_px: 6.0
      cy_offset_px: -4.0
    nominal_lens:                         # factory calibration: right near the centre
      model: fisheye                      # (fx -0.9 %, principal point within 1 px) but its
      hfov_deg: 120.0                     # distortion is too weak for the 132 deg edges
      fx_px: 322.0                        # (true 324.8); hfov is the datasheet's, for Eq. 2
      dist: [0.12, 0.0, 0.0, 0.0]
      cx_offset_px: 5.0
      cy_offset_px: -3.5
    true_mounting_deg: {roll: 1.8, pitch: -1.2, yaw: -47.5}
    nominal_yaw_deg: -50.0
  - name: right
    width: 960
    height: 540
    position_m: [2.0, 0.4, 6.0]
    true_lens:
      model: fisheye
      hfov_deg: 132.0
      dist: [0.20, 0.01, 0.0, 0.0]
      cx_offset_px: -5.0
      cy_offset_px: 3.0
    nominal_lens:
      model: fisheye
      hfov_deg: 120.0
      fx_px: 327.0
      dist: [0.12, 0.0, 0.0, 0.0]
      cx_offset_px: -4.0
      cy_offset_px: 2.5
    true_mounting_deg: {roll: -2.2, pitch: 0.9, yaw: 47.0}
    nominal_yaw_deg: 50.0
radar:
  range_m: 500.0
  n_azimuth: 1024
  n_range: 256
  beamwidth_deg: 1.8
  range_resolution_m: 12.0
  scan_period_s: 2.0
  antenna_height_m: 7.0
  threshold: 0.25
  noise_level: 0.02
nav_noise:
  position_sigma_m: 1.5
  heading_sigma_deg: 0.4
  correlation_s: 10.0
sea_state:
  roll_amp_deg: 2.0
  roll_period_s: 6.0
  pitch_amp_deg: 1.0
  pitch_period_s: 4.5
radar_segmentation:
  land_merge_m: 30.0
  land_merge_prob: 0.8
  clutter_object_prob: 0.008
  clutter_min_cells: 8
  spikes_per_frame: 1.0                 # sea spikes per scan at clutter_level 1
  spike_object_prob: 0.6
  small_miss_prob: 0.3
  land_fragments_per_frame: 1.0         # per frame at clutter_level 1
  split_prob: 0.25
  split_min_cells: 60
camera_segmentation:
  miss_area_px: [5.0, 30.0]
  confusion_prob: 0.06
  small_confusion_prob: 0.15
  false_per_frame: 0.4
  min_object_px: 3
