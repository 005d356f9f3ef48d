# The hand-eye calibration rig (`clasp calib handeye`): for each camera, the ChArUco board,
# where it is, and the arm pose the planner starts from. Lengths in mm, angles in degrees;
# joints in the robot file's order (azimuth, elevation, extension_mm, wrist roll, pitch, yaw).
# The simulator builds the same rig; on the robot, jog the arm to `home` and set the board up
# as described, then run `clasp calib handeye plan`.
eye-in-hand:                   # the D435 on the gripper; the board on a stand in front of the robot
  board: {squares_x: 9, squares_y: 6, square_mm: 30, marker_mm: 22, dictionary: DICT_5X5_100}
  home: [0, 60, 100, 0, 0, 0]  # the camera looks at the board's centre from here
  board_distance_mm: 420       # ... which stands this far ahead of it, facing it
  view_distance_mm: [280, 700] # planned views keep the board this far from the camera
  rotation_weight_mm_per_deg: 8.3  # the planner counts 0.06 deg of mount rotation like 0.5 mm (the targets' ratio)
eye-to-hand:                   # the ZED 2 on the platform; the board on a plate fixed to the gripper
  board: {squares_x: 6, squares_y: 5, square_mm: 50, marker_mm: 38, dictionary: DICT_4X4_50}
  home: [0, 70, 150, 0, 0, 0]
  board_on_tool:               # in the tool frame: the board's centre, and the board frame's orientation
    centre_mm: [0, 100, -120]  # above the tool axis, behind the palm (clear of the beam)
    rpy_deg: [45, 0, 0]        # its face turned up and back, towards the platform's camera
  view_distance_mm: [600, 2500]
  rotation_weight_mm_per_deg: 0    # none beyond the position error 1.5 m out, which rotation dominates already
joint_noise_deg: 0.1           # the encoders' noise per joint: the bundle adjustment's prior (revolute joints)
joint_noise_mm: 0.05           # ... and the extension's
max_view_angle_deg: 55         # planned views see the board at most this far off its normal
min_square_px: 16              # ... and its squares at least this large in the image
