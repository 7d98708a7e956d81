# Repeatability of the five-axis platform: ISO 9283-style pose repeatability (30 cycles over
# five poses, each approached from one side) and ISO 230-2 bidirectional runs of the X axis
# (5 runs each way over 8 irregularly spaced targets).
title: Five-axis platform repeatability (ISO 9283 poses, ISO 230-2 X axis)
kind: five-axis-repeats
seed: 0
measurement: camera
platform: platforms/paper-platform.yaml
repeats: 30                    # ISO 9283 cycles
device:
  driver: simulated
camera:
  driver: synthetic
bidirectional:
  axis: x
  runs: 5
  overrun_mm: 1.0
analysis:
  metrics: [iso9283, iso230-2]
