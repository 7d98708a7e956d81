# The NXT study (course report §1-2): a LEGO NXT differential-drive robot driven 20 times
# along each of three paths on an A0 sheet; an overhead camera measures the start and the
# end pose of every run from ArUco markers.
title: NXT differential drive - straight, left arc, right arc
description: >
  180 mm/s for 3 s, turn rate 10 %, 120 mm wheel base. Nominal end poses are the
  ICC computation of the study's section 2.4.1; the simulated robot's right wheel runs
  2 % fast, so a straight run drifts left, as the study observed.
kind: diffdrive-runs
seed: 2019
measurement: camera       # camera: rendered images, ArUco tracking | corners: projected corners | ideal: truth + noise
repeats: 20
frames: 1
samples: [start, end]
start_pose: {x_mm: 150.0, y_mm: 342.9, theta_deg: 0.0}   # map frame: x right, y up
device:
  driver: simulated       # simulated | manual (operator starts the robot)
  speed_mm_s: 180.0
  duration_s: 3.0
  turn_rate_pct: 10.0
  wheel_base_mm: 120.0
  right_wheel_bias_pct: 2.0
  traction_noise_pct: 0.6
  start_noise_mm: 1.5
  start_noise_deg: 0.4
camera:
  driver: synthetic
  image_size: [1920, 1080]
  focal_px: 1500.0
  distance_mm: 1100.0
  noise_sigma: 2.0
  map: maps/nxt-a0.yaml
conditions:
  - name: straight
  - name: left
  - name: right
analysis:
  outliers: chebyshev:0.1,0.01
  alpha: 0.05
