# Hand-eye calibration (eye-to-hand): written by `clasp calib handeye solve`
camera: eye-to-hand
frame: T_base_cam
meaning: maps points in the camera's optical frame (x right, y down, z forward) to
  the arm's base frame
units: metres; quaternion unit-norm
translation_m:
- -0.3000738
- 0.3495251
- 1.1004307
quaternion_xyzw:
- -0.494877858
- 0.639224716
- -0.465367332
- 0.360445439
method: bundle-adjustment
poses_used: 15
uncertainty:
  rotation_deg_1sigma: 0.05516
  translation_mm_1sigma: 0.8458
  working_distance_m: 1.4742
  position_mm_1sigma_at_working_distance: 0.7861
reprojection_rms_px: 0.0851
source: 'simulator: clasp calib handeye --backend sim --camera eye-to-hand --seed
  0 --poses 15 --joint-noise-deg 0.1'
created: '2026-12-15T20:18:32+00:00'
