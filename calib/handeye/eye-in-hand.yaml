# Hand-eye calibration (eye-in-hand): written by `clasp calib handeye solve`
camera: eye-in-hand
frame: T_flange_cam
meaning: maps points in the camera's optical frame (x right, y down, z forward) to
  the flange (the robot file's tool frame {T})
units: metres; quaternion unit-norm
translation_m:
- -0.0001572
- 0.1598752
- -0.0800541
quaternion_xyzw:
- -1.57e-06
- -0.308803653
- 0.951125713
- -0.000426992
method: bundle-adjustment
poses_used: 15
uncertainty:
  rotation_deg_1sigma: 0.05758
  translation_mm_1sigma: 0.3359
  working_distance_m: 0.272
  position_mm_1sigma_at_working_distance: 0.329
reprojection_rms_px: 0.0382
source: 'simulator: clasp calib handeye --backend sim --camera eye-in-hand --seed
  0 --poses 15 --joint-noise-deg 0.1'
created: '2026-12-15T19:56:05+00:00'
