# Calibration of the five-axis platform by monocular vision (seeds/000, Sections 4-5).
# 50 identification poses planned by Eq. 13-14 (A and C vary, X, Y, Z hold the target origin
# at the camera's best-focus point), identification by Eq. 15-20, then the 200-pose circle of
# the target origin about the camera Z axis before/after calibration (Eq. 21-22).
title: Five-axis platform calibration (monocular vision)
kind: five-axis-calibration
seed: 0
measurement: camera            # images; 'corners' for fast sweeps, 'ideal' for pose noise only
platform: platforms/paper-platform.yaml
device:
  driver: simulated            # the embedded platform; 'grbl' drives real axes
  unmodelled_errors: true      # 8 ppm + 1.5 um / 7 mm periodic per linear axis
camera:
  driver: synthetic
  noise_sigma: 2.0
optics:
  aperture_mm: 4.0             # depth of field about the best-focus distance
  workers: 2                   # processes rendering and measuring images
identification:
  poses: 50
  method: gauss-newton         # Eq. 19-20; 'lm' for Levenberg-Marquardt
  optimise_o1: false
validation:
  poses: 200
  tilt_amplitude_deg: 10.0     # A swings +-10 deg along the circle: five-axis linkage
