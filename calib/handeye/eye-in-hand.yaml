# Hand-eye calibration (eye-in-hand): written by `clasp calib handeye solve`
camera: eye-in-hand
frame: T_flange_cam
meaning: maps points in the camera's optical frame (x right, y down, z forward) to
  the flange (the robot file's tool frame {T})
units: metres; quaternion unit-norm
translation_m:
- -4.75e-05
- 0.1600231
- -0.079928
quaternion_xyzw:
- -0.000165819
- -0.308746378
- 0.951144387
- 4.6536e-05
method: bundle-adjustment
poses_used: 15
uncertainty:
  rotation_deg_1sigma: 0.05527
  translation_mm_1sigma: 0.2566
  working_distance_m: 0.272
  position_mm_1sigma_at_working_distance: 0.2596
reprojection_rms_px: 0.0388
source: 'simulator: clasp calib handeye --backend sim --camera eye-in-hand --seed
  0 --poses 15 --joint-noise-deg 0.1'
created: '2026-12-15T20:18:20+00:00'
