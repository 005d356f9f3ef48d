# Hand-eye calibration (eye-in-hand): written by `clasp calib handeye solve`
camera: eye-in-hand
frame: T_flange_cam
meaning: maps points in the camera's optical frame (x right, y down, z forward) to
  the flange (the robot file's tool frame {T})
units: metres; quaternion unit-norm
translation_m:
- 1.01e-05
- 0.1613314
- -0.0810165
quaternion_xyzw:
- 0.001312595
- -0.307546686
- 0.951530122
- -0.001933838
method: bundle-adjustment
poses_used: 15
uncertainty:
  rotation_deg_1sigma: 0.05515
  translation_mm_1sigma: 0.2551
  working_distance_m: 0.272
  position_mm_1sigma_at_working_distance: 0.2574
reprojection_rms_px: 0.0395
source: 'simulator: clasp calib handeye --backend sim --camera eye-in-hand --seed
  0 --poses 15 --joint-noise-deg 0.1'
created: '2026-12-20T04:26:54+00:00'
