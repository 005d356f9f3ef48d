# Hand-eye calibration (eye-to-hand): written by `clasp calib handeye solve`
camera: eye-to-hand
frame: T_base_cam
meaning: maps points in the camera's optical frame (x right, y down, z forward) to
  the arm's base frame
units: metres; quaternion unit-norm
translation_m:
- -0.2993115
- 0.3504732
- 1.0988879
quaternion_xyzw:
- -0.493547841
- 0.640113209
- -0.466045861
- 0.359815041
method: kinematic-calibration
poses_used: 30
uncertainty:
  rotation_deg_1sigma: 0.04459
  translation_mm_1sigma: 0.4893
  working_distance_m: 1.4742
  position_mm_1sigma_at_working_distance: 0.7847
reprojection_rms_px: 0.0401
source: 'clasp calib kinematics, solved with robot.calibrated.yaml: simulator: clasp
  calib kinematics --seed 1'
created: '2026-12-20T04:28:10+00:00'
