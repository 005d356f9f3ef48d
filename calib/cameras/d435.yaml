# Intel RealSense D435, colour stream at 1280 x 720 with depth aligned to it: the eye-in-hand
# camera. Nominal intrinsics (69 x 42 deg field of view).
model: d435
width: 1280
height: 720
fx: 920.0
fy: 920.0
cx: 639.5
cy: 359.5
depth:
  min_m: 0.195                 # the D435's min-Z with 848 x 480 depth aligned to colour (0.28 m at 1280 x 720 depth)
  max_m: 10.0
  noise_a: 0.008922            # as for the ZED 2: SPEC 7's figures (3.13 mm at 0.3 m, 24.72 mm at 1.5 m)
  noise_b_per_m: 0.005039
  edge_jump_m: 0.02
  edge_hole_probability: 0.6
