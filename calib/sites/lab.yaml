# An indoor bench: a few clusters hanging from a stand, no leaves, even light. For gripper
# tests, force sweeps and quick checks.
# Seeds (docs/evaluation.md): 0-999 are development seeds, on which the constants below may be
# tuned; 1000-1999 are evaluation seeds, never used to choose a value here.
name: lab
kind: bench
description: indoor test bench, clusters hung from a bar on a stand

platform_height_m: 0.75        # the arm on a table

cultivars:
  - {name: Brightwell, type: rabbiteye, share: 1.0, berry_diameter_mm: {mean: 14.0, sd: 1.2},
     berries_per_cluster: {min: 8, max: 18}, mature_fraction: {mean: 0.5, sd: 0.15}}
semi_mature_share: 0.0

detachment_force_n:
  mature: {mean: 0.66, sd: 0.32}
  immature: {mean: 2.47, sd: 0.66}

canopy:
  front_x_m: 0.95
  depth_m: 0.10
  width_m: 0.6
  cluster_z_m: [0.55, 0.75]
  clusters_per_stop: {min: 3, max: 4}
  cluster_tilt_deg: {mean: 10, sd: 5}
  canes_per_stop: {min: 1, max: 1}
  cane_radius_mm: 12
  leaf_density_per_m3: 0
  leaf_length_mm: {mean: 55, sd: 10}
  leaf_width_ratio: 0.45
  mechanics:                   # how the bush pushes back; sources in sim/canopy_physics.py
    cane_modulus_gpa: 1.5      # green cane wood
    wood_density_kg_m3: 900    # green wood, water included
    cane_segments: 6           # capsules on spring joints per cane
    damping_ratio: 0.1         # of each cane joint's own sway mode
    arm_contact_threshold_n: 3 # a contact on the arm above this is a collision event

light:
  hours: [12.0, 12.0]
  solar_noon: 12.0
  max_sun_elevation_deg: 60

cameras:
  global:
    model: zed2
    xyz_m: [-0.30, 0.35, 0.90]
    look_at_m: [1.0, 0.0, 0.6]
  eye_in_hand:
    model: d435
    xyz_mm: [0.0, 160.0, -80.0]   # in the tool frame: 160 mm above the tool axis, 80 mm behind the TCP
    rpy_deg: [-36.0, 0.0, 180.0]   # tool frame to optical frame (x right, y down, z forward), tilted
                                   # down so its axis meets z_T 140 mm ahead of the TCP (the scan stand-off),
                                   # looking over the upper finger
    handeye: calib/handeye/eye-in-hand.yaml   # T_flange_cam as calibrated: what perception uses

force_sweep: calib/force/sim_sweep.json   # grip setpoint by cluster width (calib/force/README.md)

gripper_controller: {}         # the controller's table (docs/gripper.md) as its defaults in control/gripper.py;
                               # list here only what this site changes (currents in mA, e.g. harvest_offset_ma: 30)
