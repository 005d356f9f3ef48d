# Stereolabs ZED 2, left camera at HD720: the global (eye-to-hand) camera. Nominal intrinsics
# (2.12 mm lens, ~101 deg horizontal field of view); a calibrated camera's go here.
model: zed2
width: 1280
height: 720
fx: 527.0
fy: 527.0
cx: 639.5
cy: 359.5
depth:
  min_m: 0.3
  max_m: 20.0
  # sigma(z) = noise_a * z + noise_b_per_m * z^2, through SPEC 7's figures for RGB-D cameras:
  # RMSE 3.13 mm at 0.30 m and 24.72 mm at 1.50 m.
  noise_a: 0.008922
  noise_b_per_m: 0.005039
  edge_jump_m: 0.04            # a neighbour this much nearer or farther makes a depth edge
  edge_hole_probability: 0.6   # share of edge pixels that report no depth
