# Hand-eye calibration (eye-to-hand): written by `clasp calib handeye solve`
camera: eye-to-hand
frame: T_base_cam
meaning: maps points in the camera's optical frame (x right, y down, z forward) to
  the arm's base frame
units: metres; quaternion unit-norm
translation_m:
- -0.3022016
- 0.3484152
- 1.0990806
quaternion_xyzw:
- -0.493438284
- 0.639345675
- -0.466193249
- 0.361136571
method: bundle-adjustment
poses_used: 15
uncertainty:
  rotation_deg_1sigma: 0.0569
  translation_mm_1sigma: 0.8842
  working_distance_m: 1.4742
  position_mm_1sigma_at_working_distance: 0.8054
reprojection_rms_px: 0.0954
source: 'simulator: clasp calib handeye --backend sim --camera eye-to-hand --seed
  0 --poses 15 --joint-noise-deg 0.1'
created: '2026-12-20T04:27:05+00:00'
