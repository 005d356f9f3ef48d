# The CLASP arm (SPEC 1.1): nominal CAD values. Edit this file for a real robot's measured
# table; no DH value lives in code.
#
# Standard DH: T_i = Rz(theta) Tz(d) Tx(a) Rx(alpha).
#   revolute joint:  theta = theta_offset_deg + sign * q,  d = d_mm (fixed)
#   prismatic joint: d = d_mm + sign * q,                  theta = theta_offset_deg (fixed)
# Limits are in the joint variable q: *_deg for revolute joints, *_mm for prismatic ones.
# The last frame is the tool frame {T}: origin at the tool centre point, z_T the approach
# axis, x_T the finger closure axis, y_T the band transport axis.
name: clasp-6dof
joints:
  - {name: azimuth,     type: revolute,  theta_offset_deg: 0,   sign: 1,  d_mm: 232.78, a_mm: 0,      alpha_deg: -90, lower_deg: -90, upper_deg: 65}
  - {name: elevation,   type: revolute,  theta_offset_deg: 0,   sign: 1,  d_mm: 0,      a_mm: -36.69, alpha_deg: 90,  lower_deg: -15, upper_deg: 90}
  - {name: extension,   type: prismatic, theta_offset_deg: 90,  sign: 1,  d_mm: 764.25, a_mm: 0,      alpha_deg: 90,  lower_mm: 0,    upper_mm: 396}
  - {name: wrist_roll,  type: revolute,  theta_offset_deg: -90, sign: 1,  d_mm: 0,      a_mm: -24,    alpha_deg: 90,  lower_deg: -30, upper_deg: 30}
  - {name: wrist_pitch, type: revolute,  theta_offset_deg: -90, sign: -1, d_mm: 0,      a_mm: 0,      alpha_deg: 90,  lower_deg: -60, upper_deg: 20}
  - {name: wrist_yaw,   type: revolute,  theta_offset_deg: 180, sign: 1,  d_mm: 148,    a_mm: 0,      alpha_deg: 0,   lower_deg: -45, upper_deg: 45}

# Actuators (SPEC 1.2), in joint order. Speed and acceleration limits are the joint-space
# profile each actuator follows (steppers: the firmware's trapezoid; Dynamixels: their profile
# velocity and acceleration). They are estimates for this arm; set the real robot's here.
# Jerk limits bound the planned moves (`clasp harvest --motion fast`, Ruckig); the devices
# still follow each streamed setpoint with their own trapezoid. Estimates: the steppers swing
# the boom, whose first bending mode is taken as about 5 Hz, so their acceleration ramps over
# about one period (0.2 s: 300 and 200 deg/s^3); the Dynamixels carry the light wrist and
# ramp over 0.1 s (4000 deg/s^3, or mm/s^3).
# Stall torque (force, for the prismatic joint) at the joint, the URDF's effort limit:
# - Dynamixels at 12 V, from ROBOTIS' e-manual: XC430-W150 1.6 N m, 2XC430-W250 1.8 N m; the
#   extension's 1.6 N m through its 20 mm/rad belt is 80 N.
# - steppers: estimates, a NEMA23 of 1.26 N m holding torque (23HS22 class) through its
#   gearbox at a typical efficiency: the 47:1 planetary at 0.8 (47 N m), the 40:1 worm at 0.5
#   (25 N m). Set the real robot's.
# - contact_force_n / contact_torque_nm (Dynamixel joints only; the steppers report no load):
#   the Present Load past which a watched move (the aware planner's approach) is held back by
#   something it cannot push aside, and is stopped before the servo presses on at its stall.
#   The extension's: half its stall. On the simulator its free moves need up to 3.4 N and
#   approaches that push leaves and canes aside and still arrive 6-20 N (dev seed 206); a
#   6 N limit stopped those and cost 19 of 136 grasps on dev seeds 206-211. The wrist's free
#   moves reach their servos' stall for a tick now and then as they speed up or slow down
#   (40 of 9320 free moving ticks, dev seed 206), so no limit below the stall tells a block
#   there: none is watched. Set the real robot's from its own moves (its belt and slides add
#   friction).
actuators:
  azimuth:     {kind: stepper,   model: NEMA23-47:1-belt, max_speed_deg_s: 30,  max_accel_deg_s2: 60,  max_jerk_deg_s3: 300,  stall_torque_nm: 47}
  elevation:   {kind: stepper,   model: NEMA23-40:1-worm, max_speed_deg_s: 20,  max_accel_deg_s2: 40,  max_jerk_deg_s3: 200,  stall_torque_nm: 25}
  extension:   {kind: dynamixel, model: XC430-W150,       max_speed_mm_s: 150,  max_accel_mm_s2: 400, max_jerk_mm_s3: 4000, stall_force_n: 80, contact_force_n: 40}
  wrist_roll:  {kind: dynamixel, model: 2XC430-W250,      max_speed_deg_s: 120, max_accel_deg_s2: 400, max_jerk_deg_s3: 4000, stall_torque_nm: 1.8}
  wrist_pitch: {kind: dynamixel, model: 2XC430-W250,      max_speed_deg_s: 120, max_accel_deg_s2: 400, max_jerk_deg_s3: 4000, stall_torque_nm: 1.8}
  wrist_yaw:   {kind: dynamixel, model: XC430-W150,       max_speed_deg_s: 120, max_accel_deg_s2: 400, max_jerk_deg_s3: 4000, stall_torque_nm: 1.6}

# The rolling-band gripper at the tool frame (SPEC 1.2): fingers close along x_T, the bands
# transport along y_T; detached berries drop into the net beyond the band end.
gripper:
  opening_mm: 100               # g: maximum finger opening
  band_contact_length_mm: 100   # c: effective band contact length
  finger_height_mm: 45          # band surface extent along z_T
  finger_model: XC330-M288
  band_model: XC330-M288
  band_gearing: 0.6
  # The gripper sits on the yaw flange turned 90 deg about z_T: at a straight wrist the band
  # axis y_T is then vertical and the fingers close horizontally, as hanging clusters need.
  # With 0 the tool frame is SPEC 1.1's last frame literally, whose y_T lies along the
  # horizontal elevation axis: with +/-45 deg of yaw no hanging cluster can be aligned
  # (task-mode grasps on tifton-like clusters: beta median 22 deg at 0, 0.2 deg at 90).
  mount_roll_deg: 90
  finger_mm_per_rad: 31         # the four-bar linkage moves a band surface about this far per radian of its servo
  band_roller_radius_mm: 10     # the band's drive roller (after the 0.6:1 gearing)

# The stepper controller (Arduino Mega 2560, firmware/arduino/): which axis drives which joint
# and the gearing from motor steps to the joint. The firmware steps at most 2000 times a
# second, so the DM556Y drivers are set to 400 pulses per motor revolution. The azimuth's
# timing-belt ratio is a placeholder: set the real robot's.
steppers:
  baud: 115200
  joints:
    azimuth:   {axis: 0, pulses_per_motor_rev: 400, gearbox: 47, belt: 1.0}
    elevation: {axis: 1, pulses_per_motor_rev: 400, gearbox: 40, belt: 1.0}

# The Dynamixel bus (Protocol 2.0; one line for all): ids, models and operating modes. The
# steppers (azimuth, elevation) are on the Arduino, not here. mm_per_rad converts a servo's
# angle to its joint's travel (the extension's timing belt); the fingers and bands take theirs
# from the gripper section.
bus:
  baud: 1000000
  servos:
    extension:    {id: 3,  model: XC430-W150,  mode: 4, mm_per_rad: 20}
    wrist_roll:   {id: 4,  model: 2XC430-W250, mode: 3}
    wrist_pitch:  {id: 5,  model: 2XC430-W250, mode: 3}
    wrist_yaw:    {id: 6,  model: XC430-W150,  mode: 3}
    finger_left:  {id: 7,  model: XC330-M288,  mode: 5}
    finger_right: {id: 8,  model: XC330-M288,  mode: 5}
    band_left:    {id: 9,  model: XC330-M288,  mode: 1}
    band_right:   {id: 10, model: XC330-M288,  mode: 1}

# Inverse kinematics (SPEC 2.1).
ik:
  travel_joint: extension          # u(q) = direction of dp/d(this joint), aligned with z_T in task mode
  straight_wrist_joint: wrist_pitch  # pulled weakly towards 0 in task mode
  scale_position_mm: 5             # eps_p
  scale_orientation_deg: 10        # eps_R
  scale_travel_axis_deg: 5         # eps_u
  scale_straight_wrist_deg: 33     # eps_theta
