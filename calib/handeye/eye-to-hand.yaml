# Hand-eye calibration (eye-to-hand): written by `clasp calib handeye solve`
camera: eye-to-hand
frame: T_base_cam
meaning: maps points in the camera's optical frame (x right, y down, z forward) to
  the arm's base frame
units: metres; quaternion unit-norm
translation_m:
- -0.2996851
- 0.3496166
- 1.1015044
quaternion_xyzw:
- -0.494789182
- 0.639602913
- -0.46516235
- 0.360160752
method: bundle-adjustment
poses_used: 15
uncertainty:
  rotation_deg_1sigma: 0.0691
  translation_mm_1sigma: 1.168
  working_distance_m: 1.4742
  position_mm_1sigma_at_working_distance: 0.8907
reprojection_rms_px: 0.0898
source: 'simulator: clasp calib handeye --backend sim --camera eye-to-hand --seed
  0 --poses 15 --joint-noise-deg 0.1'
created: '2026-12-15T19:56:11+00:00'
