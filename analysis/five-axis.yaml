# Published values of the five-axis calibration paper (seed 000_cefdc6fe547e9efc.txt), with their
# section/figure, and how seeprobe recomputes each: the paper's platform is simulated at its error
# scale (seeprobe's five-axis room, issue 6), its protocols are run, and the analysis JSON of the
# runs is compared here. No raw data was published ("available from the corresponding author").
study: five-axis
title: "Five-axis platform calibration by monocular vision: before/after errors, reductions, single-axis checks"
seed: 000_cefdc6fe547e9efc.txt
data:
  raw: "none published; the paper's platform is simulated"
parameters:
  calibration_protocol: protocols/five-axis-calibration.yaml
  distance_protocol: protocols/single-axis-distance.yaml
  overrides: []                 # tests: e.g. ["measurement=corners"]
computations:
  simulated: >-
    `seeprobe run` of the protocol on the simulated platform (hidden true geometric errors at the
    paper's scale, unmodelled position-dependent errors on), identification by iterated least
    squares (Eq. 15-20), then the 200-pose circle (Eq. 21-22) with the nominal and the identified
    parameters; values from the analysis JSON (calibration.validation..., distance_check...)
  internal: "the paper's own numbers against each other (a reduction is (before - after)/before)"
simulation_stands_for:
  hidden true parameters: "the paper's real platform's position-independent geometric errors (PIGEs), drawn at its scale"
  unmodelled errors: "what the paper's PIGE-only model cannot absorb: 8 ppm scale and a 1.5 um, 7 mm-period error per linear axis (position-dependent errors)"
  synthetic camera: "the monocular camera on the Z axis and the 14x14-corner, 2 mm checkerboard on the C table"
  encoder noise: "the motor encoder values Q (about 0.5 um)"
  identification poses: "the N images of the automatic acquisition (Eq. 13-14 pose planning; N is not stated in the paper)"
  validation circle: "trajectory T1: 200 poses of the target origin on a circle about the camera's Z axis"
published:
  position.before.mean: {source: "section 5, Fig. 12", quantity: "mean position error before calibration (um)", value: 108.70, tolerance: {factor: 2}}
  position.before.max: {source: "section 5, Fig. 12", quantity: "max position error before calibration (um)", value: 125.30, tolerance: {factor: 2}}
  position.after.mean: {source: "section 5, Fig. 12", quantity: "mean position error after calibration (um)", value: 22.33, tolerance: {at_most: true}}
  position.after.max: {source: "section 5, Fig. 12", quantity: "max position error after calibration (um)", value: 36.01, tolerance: {at_most: true}}
  orientation.before.mean: {source: "section 5, Fig. 13", quantity: "mean orientation error before calibration (deg)", value: 0.265, tolerance: {factor: 2}}
  orientation.before.max: {source: "section 5, Fig. 13", quantity: "max orientation error before calibration (deg)", value: 0.365, tolerance: {factor: 2}}
  orientation.after.mean: {source: "section 5, Fig. 13", quantity: "mean orientation error after calibration (deg)", value: 0.0357, tolerance: {at_most: true}}
  orientation.after.max: {source: "section 5, Fig. 13", quantity: "max orientation error after calibration (deg)", value: 0.0789, tolerance: {at_most: true}}
  reduction.position: {source: "abstract, section 6 (2)", quantity: "reduction of the mean position error (%)", value: 79.46, tolerance: {at_least: true}}
  reduction.orientation: {source: "abstract, section 6 (2)", quantity: "reduction of the mean orientation error (%)", value: 86.53, tolerance: {at_least: true}}
  conclusion.position_reduced_by_um: {source: "section 6 (2)", quantity: "'the average position error ... is reduced by 22.33 um, from 108.70 um' (um)", value: 22.33, tolerance: {abs: 0.01}}
  single_axis.X.max_abs_um: {source: "section 3.3, Fig. 6", quantity: "single-axis distance error, X, 10 steps of 1 mm: 'below 5 um' (max |d_e|, um)", value: 5, tolerance: {at_most: true}}
  single_axis.Y.max_abs_um: {source: "section 3.3, Fig. 6", quantity: "single-axis distance error, Y, 10 steps of 1 mm: 'below 5 um' (max |d_e|, um)", value: 5, tolerance: {at_most: true}}
  single_axis.Z.max_abs_um: {source: "section 3.3, section 6 (1)", quantity: "target position measurement error with Z well focused: 'below 10 um' (max |d_e|, um)", value: 10, tolerance: {at_most: true}}
