# Single-axis distance checks (seeds/000, Section 3.3, Fig. 6): X, Y and Z each moved 1 mm ten
# times in one direction from the best-focus pose; d_a from the encoders, d_m from vision,
# d_e = d_m - d_a per step. Z moves away from best focus, so its error grows with the blur.
title: Single-axis 1 mm distance checks (vision vs encoders)
kind: single-axis-distance
seed: 0
measurement: camera
platform: platforms/paper-platform.yaml
device:
  driver: simulated
camera:
  driver: synthetic
distance:
  axes: [x, y, z]
  step_mm: 1.0
  steps: 10
