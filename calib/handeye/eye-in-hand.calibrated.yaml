# Hand-eye calibration (eye-in-hand): written by `clasp calib handeye solve`
camera: eye-in-hand
frame: T_flange_cam
meaning: maps points in the camera's optical frame (x right, y down, z forward) to
  the flange (the robot file's tool frame {T})
units: metres; quaternion unit-norm
translation_m:
- -0.0004417
- 0.1603356
- -0.0796545
quaternion_xyzw:
- 0.000882062
- -0.31140236
- 0.950272118
- -0.003270246
method: kinematic-calibration
poses_used: 30
uncertainty:
  rotation_deg_1sigma: 0.05074
  translation_mm_1sigma: 0.2942
  working_distance_m: 0.272
  position_mm_1sigma_at_working_distance: 0.3237
reprojection_rms_px: 0.0401
source: 'clasp calib kinematics, solved with robot.calibrated.yaml: simulator: clasp
  calib kinematics --seed 1'
created: '2026-12-20T04:28:10+00:00'
