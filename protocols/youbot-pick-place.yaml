# The youBot study (course report §4): a KUKA youBot arm places blocks of three masses at
# three poses; 20 placements each, 50 camera frames per placement (the frame mean is the
# sample; `export --frames` keeps every frame for the single-frame comparison of Table 9).
title: youBot pick and place - three masses at three poses
kind: arm-pick-place
seed: 2019
measurement: ideal        # 9000 frames: ideal is instant, corners ~1 min, camera (rendered images) ~10-20 min
repeats: 20
frames: 50
samples: [place]
device:
  driver: simulated       # simulated | manual
  bias_mm_per_kg: 6.0
  bias_deg_per_kg: 1.5
  spread_mm: 0.6
  spread_mm_per_kg: 2.0
  spread_deg: 0.25
  spread_deg_per_kg: 0.8
  settling_mm_per_kg: 2.5
  settling_tau_frames: 6.0
camera:
  driver: synthetic
  image_size: [1920, 1080]
  focal_px: 1400.0
  distance_mm: 900.0
  noise_sigma: 2.0
  map: maps/youbot-table.yaml
conditions:   # block masses are the study's small / medium / large blocks (masses assumed)
  - {name: small-straight,  mass_g: 50,  nominal: {x_mm: 350.0, y_mm:    0.0, theta_deg:   0.0}}
  - {name: small-left,      mass_g: 50,  nominal: {x_mm: 250.0, y_mm:  250.0, theta_deg:  45.0}}
  - {name: small-right,     mass_g: 50,  nominal: {x_mm: 250.0, y_mm: -250.0, theta_deg: -45.0}}
  - {name: medium-straight, mass_g: 150, nominal: {x_mm: 350.0, y_mm:    0.0, theta_deg:   0.0}}
  - {name: medium-left,     mass_g: 150, nominal: {x_mm: 250.0, y_mm:  250.0, theta_deg:  45.0}}
  - {name: medium-right,    mass_g: 150, nominal: {x_mm: 250.0, y_mm: -250.0, theta_deg: -45.0}}
  - {name: large-straight,  mass_g: 400, nominal: {x_mm: 350.0, y_mm:    0.0, theta_deg:   0.0}}
  - {name: large-left,      mass_g: 400, nominal: {x_mm: 250.0, y_mm:  250.0, theta_deg:  45.0}}
  - {name: large-right,     mass_g: 400, nominal: {x_mm: 250.0, y_mm: -250.0, theta_deg: -45.0}}
analysis:
  outliers: chebyshev:0.1,0.01
  alpha: 0.05
  pairs: same-nominal     # Welch tests between masses placed at the same pose (the study's design)
