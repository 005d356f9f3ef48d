# Tifton, Georgia: the blueberry research farm of the field trial (SPEC 7). What the simulator
# needs of the place and of this machine there. Lengths in the arm base frame (x forward at
# azimuth 0, z up), unless the key says otherwise.
# Seeds (docs/evaluation.md): 0-999 are development seeds, on which the constants below may be
# tuned; 1000-1999 are evaluation seeds, never used to choose a value here.
name: tifton
kind: field
description: open-field rabbiteye and southern highbush rows, harvested from a Rover Robotics MAX platform

platform_height_m: 0.45        # the arm base sits this high above the ground
# The simulated arm differs from calib/robot.yaml as a hand-built arm does (sim/kinematic_error.py):
# this machine's error is seed 1's, the nearest to the median of seeds 0-7 (the tool 4.5 mm from
# where the file puts it, median over the workspace). `clasp calib kinematics` finds it.
kinematic_error: 1

cultivars:                     # SPEC 7; berry sizes are typical for each cultivar
  - {name: Alapaha,    type: southern highbush, share: 0.34, berry_diameter_mm: {mean: 15.0, sd: 1.3},
     berries_per_cluster: {min: 5, max: 22}, mature_fraction: {mean: 0.50, sd: 0.20}}
  - {name: Brightwell, type: rabbiteye,         share: 0.33, berry_diameter_mm: {mean: 14.0, sd: 1.2},
     berries_per_cluster: {min: 6, max: 25}, mature_fraction: {mean: 0.45, sd: 0.20}}
  - {name: Vernon,     type: rabbiteye,         share: 0.33, berry_diameter_mm: {mean: 16.0, sd: 1.4},
     berries_per_cluster: {min: 5, max: 20}, mature_fraction: {mean: 0.50, sd: 0.20}}
semi_mature_share: 0.02        # of immature berries; coloured between green and blue, labelled immature (SPEC 4)

detachment_force_n:            # SPEC 6, field clipper measurements
  mature: {mean: 0.66, sd: 0.32}
  immature: {mean: 2.47, sd: 0.66}

canopy:                        # the bush section in front of the robot at each stop
  front_x_m: 0.85              # nearest face of the row
  depth_m: 0.45
  width_m: 1.6                 # along y, centred on the robot
  cluster_z_m: [0.15, 1.25]    # heights where clusters hang
  clusters_per_stop: {min: 10, max: 16}
  cluster_tilt_deg: {mean: 25, sd: 15}   # stem axis away from hanging straight down
  canes_per_stop: {min: 4, max: 7}
  cane_radius_mm: 10
  leaf_density_per_m3: 6300    # with 60 mm leaves: about 40% of clusters visible from the global camera (SPEC 7)
  leaf_length_mm: {mean: 60, sd: 10}
  leaf_width_ratio: 0.45
  mechanics:                   # how the bush pushes back; sources in sim/canopy_physics.py
    cane_modulus_gpa: 1.5      # green cane wood
    wood_density_kg_m3: 900    # green wood, water included
    cane_segments: 6           # capsules on spring joints per cane
    damping_ratio: 0.1         # of each cane joint's own sway mode
    arm_contact_threshold_n: 3 # a contact on the arm above this is a collision event

light:
  hours: [7.0, 19.0]           # harvesting through the day under changing light
  solar_noon: 13.5
  max_sun_elevation_deg: 75

cameras:
  global:                      # ZED 2 on the platform, looking at the row
    model: zed2
    xyz_m: [-0.30, 0.35, 1.10]
    look_at_m: [1.05, 0.0, 0.65]
    handeye: calib/handeye/eye-to-hand.yaml   # the calibrated mount perception uses (`clasp calib handeye`)
  eye_in_hand:                 # D435 above the gripper, looking along the approach z_T
    model: d435
    xyz_mm: [0.0, 160.0, -80.0]   # in the tool frame: 160 mm above the tool axis, 80 mm behind the TCP
    rpy_deg: [-36.0, 0.0, 180.0]   # tool frame to optical frame (x right, y down, z forward), tilted
                                   # down so its axis meets z_T 140 mm ahead of the TCP (the scan stand-off),
                                   # looking over the upper finger
    handeye: calib/handeye/eye-in-hand.yaml   # T_flange_cam as calibrated: what perception uses

force_sweep: calib/force/sim_sweep.json   # grip setpoint by cluster width (calib/force/README.md)
grip_width_mm:                 # the width the setpoint is read at: the estimate weighed against a survey
  survey: {mean: 32.2, sd: 2.2}   # the row's clusters, measured across (here the simulated row's: seeds 100-119, 789 clusters)
  estimate_sd: 5.2             # the harvest's width error at grasp time, and its mean (dev seeds 206-217 at
  estimate_bias: -2.5          # e385fd1, 293 clusters): the cloud tends to miss an outermost berry, so it reads narrow

detector:                      # `--detector yolo`: the learned detector (models/README.md says how it was made)
  weights: models/berry-yolo26n.onnx   # ONNX Runtime; the .pt beside it runs on PyTorch
  conf:                        # each camera's confidence floor: the global stage wants recall (a few mature
    global: 0.25               # boxes propose a cluster), the local one precision (false boxes bend the cloud's
    eye_in_hand: 0.45          # axis): 0.25 -> 0.45 took seed 1's median axis error 30.5 -> 17.8 deg
  imgsz:                       # each camera's frames at the model's input, chosen on the validation splits (models/README.md)
    global: 3840
    eye_in_hand: 896
  # slice_px: {global: 320}    # sliced inference (SAHI) in slices of this side, each at the frame's scale; off here:
                               # with this model it found fewer mature berries in reach than the window (bench/README.md)

gripper_controller: {}         # the controller's table (docs/gripper.md) as its defaults in control/gripper.py;
                               # list here only what this site changes (currents in mA, e.g. harvest_offset_ma: 30)
