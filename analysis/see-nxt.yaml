# Published values of the LEGO NXT study (seed 001_191359af99f4f73f.txt, Tasks 1-2), transcribed
# from the seed with their table/figure, and how seeprobe recomputes each.
# `seeprobe reproduce see-nxt --data DIR` (or $SEEPROBE_NXT_DATA) reads the authors' raw files;
# nothing of the data is copied into the project.
study: see-nxt
title: "LEGO NXT end-pose study: Table 2, Figs. 16-18 and the chi-squared values of section 2.4"
seed: 001_191359af99f4f73f.txt
data:
  env: SEEPROBE_NXT_DATA
  files: [start.txt, forward.txt, left.txt, right.txt, Results.xlsx]
  published_at: >-
    https://github.com/njanirudh/SEE-Project (the authors' repository, cited in sections 1.3.2
    and 2.2 of the seed): the marker files in Reports/Results/ and Assignment 2/Text/, the sheet
    as Assignment 2/Results.xlsx, the camera file as src/calibration.yaml
  description: >-
    One Python dict per line, {'back': (u, v), 'front': (u, v)}: pixel centres of the marker on
    the robot's origin (back) and of the front marker in the rectified, cropped sheet image, u to
    the right, v down. 89 start rows, 21 forward, 21 left, 22 right runs; start rows are not
    paired with the runs. Results.xlsx holds the same integers per condition (labelled "mm") for
    86 start rows and 19 forward, 19 left, 22 right runs (the first two forward and left runs
    are not in the sheet) plus the authors' heading column.
conventions:
  coordinates: >-
    x_px, y_px as in the files (y down). The files carry no sheet scale; the authors label the
    same integers "mm" (a rectified sheet at a nominal 1 mm per pixel), and so does this audit
    where it compares with their mm.
  heading: >-
    theta_deg = atan2(-(v_front - v_back), u_front - u_back): counter-clockwise positive as seen
    from above with y up, the sign Table 2 prints (left arc positive). Means of headings are
    circular means.
parameters:
  outliers: "chebyshev:0.1,0.01"     # the seed's pp1, pp2 (section 2.3.1), done right in seeprobe.stats
  chi2_bins: null                    # null: equiprobable bins with expected counts >= 5
  start_heading_deg: 0.0             # the template's axis: the ICC arc starts along the sheet's x axis
computations:
  correct: >-
    all runs of the .txt files; mean = sum/n; variance ddof=1 (px^2, and deg^2 about the circular
    mean); headings counter-clockwise positive; chi-squared = Pearson's statistic on counts in
    equiprobable bins of the fitted normal, expected counts >= 5, dof = bins - 3
    (seeprobe.stats.chi2_normality); PCA on the sample covariance (seeprobe.stats.pca)
  chebyshev: >-
    as 'correct' after the two-stage Chebyshev exclusion of seeprobe.stats (chebyshev:0.1,0.01,
    every original point judged against the stage-2 limits, ddof=1), per variable
  seed: >-
    the seed's own method, replicated in seeprobe/reproduce/see_nxt.py (functions seed_*):
    Results.xlsx rows; mean = sum/(n-1); variance = numpy's default ddof=0; printed truncated
    to 2 decimals; the chi-squared 'statistic' of the authors' Chi-Square.py (histogram
    densities against the normal pdf at 50 grid points); for Figs. 16-17 the sheet's own
    heading column, whose sign is the image's (y down)
published:
  # --- the protocol -------------------------------------------------------------------------
  runs.forward: {source: "section 1.3.1 step 7, section 2.5", quantity: "runs per trajectory, forward", value: 20, tolerance: {abs: 0}}
  runs.left: {source: "section 1.3.1 step 7, section 2.5", quantity: "runs per trajectory, left", value: 20, tolerance: {abs: 0}}
  runs.right: {source: "section 1.3.1 step 7, section 2.5", quantity: "runs per trajectory, right", value: 20, tolerance: {abs: 0}}

  # --- Table 2: Observed Parameters -------------------------------------------------------
  table2.forward.mean_x: {source: Table 2, quantity: "Mean_X(mm), forward", value: 765.83, tolerance: {abs: 0.01}}
  table2.right.mean_x: {source: Table 2, quantity: "Mean_X(mm), right", value: 700.38, tolerance: {abs: 0.01}}
  table2.left.mean_x: {source: Table 2, quantity: "Mean_X(mm), left", value: 690.38, tolerance: {abs: 0.01}}
  table2.forward.mean_y: {source: Table 2, quantity: "Mean_Y(mm), forward", value: 335.11, tolerance: {abs: 0.01}}
  table2.right.mean_y: {source: Table 2, quantity: "Mean_Y(mm), right", value: 520.14, tolerance: {abs: 0.01}}
  table2.left.mean_y: {source: Table 2, quantity: "Mean_Y(mm), left", value: 171.27, tolerance: {abs: 0.01}}
  table2.forward.mean_theta: {source: Table 2, quantity: "Mean_Theta(deg), forward", value: 14.45, tolerance: {abs: 0.01}}
  table2.right.mean_theta: {source: Table 2, quantity: "Mean_Theta(deg), right", value: -24.81, tolerance: {abs: 0.01}}
  table2.left.mean_theta: {source: Table 2, quantity: "Mean_Theta(deg), left", value: 40.88, tolerance: {abs: 0.01}}
  table2.forward.var_x: {source: Table 2, quantity: "Variance_X(mm) '± 10.56', forward", value: 10.56, tolerance: {abs: 0.01}}
  table2.right.var_x: {source: Table 2, quantity: "Variance_X(mm) '± 12.52', right", value: 12.52, tolerance: {abs: 0.01}}
  table2.left.var_x: {source: Table 2, quantity: "Variance_X(mm) '± 15.83', left", value: 15.83, tolerance: {abs: 0.01}}
  table2.forward.var_y: {source: Table 2, quantity: "Variance_Y(mm) '± 104.03', forward", value: 104.03, tolerance: {abs: 0.01}}
  table2.right.var_y: {source: Table 2, quantity: "Variance_Y(mm) '± 104.06', right", value: 104.06, tolerance: {abs: 0.01}}
  table2.left.var_y: {source: Table 2, quantity: "Variance_Y(mm) '± 104.61', left", value: 104.61, tolerance: {abs: 0.01}}
  table2.forward.var_theta: {source: Table 2, quantity: "Variance_Theta(deg) '± 10.8', forward", value: 10.8, tolerance: {abs: 0.05}}
  table2.right.var_theta: {source: Table 2, quantity: "Variance_Theta(deg) '± 0.39', right", value: 0.39, tolerance: {abs: 0.01}}
  table2.left.var_theta: {source: Table 2, quantity: "Variance_Theta(deg) '± 0.91', left", value: 0.91, tolerance: {abs: 0.01}}

  # --- section 2.4.1: the true pose from the instantaneous centre of curvature ---------------
  icc.speed_mm_s: {source: "section 2.4.1", quantity: "SPEED (mm/s)", value: 180, tolerance: {abs: 0}}
  icc.sleep_s: {source: "section 2.4.1", quantity: "SLEEP_TIME (s)", value: 3, tolerance: {abs: 0}}
  icc.turn_rate_pct: {source: "section 2.4.1", quantity: "TURN_RATE (%)", value: 10, tolerance: {abs: 0}}
  icc.wheel_base_mm: {source: "section 2.4.1", quantity: "l, distance between the wheels (mm)", value: 120, tolerance: {abs: 0}}
  icc.straight_d_mm: {source: "section 2.4.1", quantity: "d = SPEED x TIME (mm)", value: 540, tolerance: {abs: 0.5}}
  icc.v_l_mm_s: {source: "section 2.4.1", quantity: "V_l = 180/100 x (180 - 10) (mm/s), as printed", value: 162, tolerance: {abs: 0.5}}
  icc.radius_mm: {source: "section 2.4.1", quantity: "R = l/2 (V_l + V_r)/(V_r - V_l) (mm)", value: 1140, tolerance: {abs: 0.5}}
  icc.omega_rad_s: {source: "section 2.4.1", quantity: "omega = (V_r - V_l)/l (rad/s)", value: 0.15, tolerance: {abs: 0.0005}}
  icc.turn_deg: {source: "section 2.4.1", quantity: "omega x SLEEP_TIME = 0.45 rad (deg)", value: 25.78, tolerance: {abs: 0.01}}

  # --- Figs. 16-18: true pose, achieved mean pose, difference ---------------------------------
  fig16.true_x: {source: "Fig. 16 (right arc)", quantity: "true x (mm), right", value: 730, tolerance: {abs: 5}}
  fig16.true_y: {source: "Fig. 16 (right arc)", quantity: "true y (mm), right", value: 510, tolerance: {abs: 5}}
  fig16.true_theta: {source: "Fig. 16 (right arc)", quantity: "true heading (deg), right", value: 29, tolerance: {abs: 1}}
  fig16.achieved_x: {source: "Fig. 16 (right arc)", quantity: "achieved mean x (mm), right", value: 700.38, tolerance: {abs: 0.01}}
  fig16.achieved_y: {source: "Fig. 16 (right arc)", quantity: "achieved mean y (mm), right", value: 520.14, tolerance: {abs: 0.01}}
  fig16.achieved_theta: {source: "Fig. 16 (right arc)", quantity: "achieved mean heading (deg), right", value: 24.814, tolerance: {abs: 0.001}}
  fig16.difference_x: {source: "Fig. 16 (right arc)", quantity: "difference x (mm), right", value: 30.38, tolerance: {abs: 0.01}}
  fig16.difference_y: {source: "Fig. 16 (right arc)", quantity: "difference y (mm), right", value: 10.14, tolerance: {abs: 0.01}}
  fig16.difference_theta: {source: "Fig. 16 (right arc)", quantity: "difference heading (deg), right", value: 4.18, tolerance: {abs: 0.01}}
  fig17.true_x: {source: "Fig. 17 (left arc)", quantity: "true x (mm), left", value: 686, tolerance: {abs: 5}}
  fig17.true_y: {source: "Fig. 17 (left arc)", quantity: "true y (mm), left", value: 162, tolerance: {abs: 5}}
  fig17.true_theta: {source: "Fig. 17 (left arc)", quantity: "true heading (deg), left", value: -38, tolerance: {abs: 1}}
  fig17.achieved_x: {source: "Fig. 17 (left arc)", quantity: "achieved mean x (mm), left", value: 690.38, tolerance: {abs: 0.01}}
  fig17.achieved_y: {source: "Fig. 17 (left arc)", quantity: "achieved mean y (mm), left", value: 171.27, tolerance: {abs: 0.01}}
  fig17.achieved_theta: {source: "Fig. 17 (left arc)", quantity: "achieved mean heading (deg), left", value: -40.88, tolerance: {abs: 0.01}}
  fig17.difference_x: {source: "Fig. 17 (left arc)", quantity: "difference x (mm), left", value: 4.38, tolerance: {abs: 0.01}}
  fig17.difference_y: {source: "Fig. 17 (left arc)", quantity: "difference y (mm), left", value: -9.27, tolerance: {abs: 0.01}}
  fig17.difference_theta: {source: "Fig. 17 (left arc)", quantity: "difference heading (deg), left", value: 2.88, tolerance: {abs: 0.01}}
  fig18.true_x: {source: "Fig. 18 (straight)", quantity: "true x (mm), straight", value: 720, tolerance: {abs: 5}}
  fig18.true_y: {source: "Fig. 18 (straight)", quantity: "true y (mm), straight", value: 302, tolerance: {abs: 5}}
  fig18.true_theta: {source: "Fig. 18 (straight)", quantity: "true heading (deg), straight", value: 0, tolerance: {abs: 1}}
  fig18.achieved_x: {source: "Fig. 18 (straight)", quantity: "achieved mean x (mm), straight", value: 765.83, tolerance: {abs: 0.01}}
  fig18.achieved_y: {source: "Fig. 18 (straight)", quantity: "achieved mean y (mm), straight", value: 335.11, tolerance: {abs: 0.01}}
  fig18.achieved_theta: {source: "Fig. 18 (straight)", quantity: "achieved mean heading (deg), straight", value: 14.45, tolerance: {abs: 0.01}}
  fig18.difference_x: {source: "Fig. 18 (straight)", quantity: "difference x (mm), straight", value: 45.83, tolerance: {abs: 0.01}}
  fig18.difference_y: {source: "Fig. 18 (straight)", quantity: "difference y (mm), straight", value: 33.11, tolerance: {abs: 0.01}}
  fig18.difference_theta: {source: "Fig. 18 (straight)", quantity: "difference heading (deg), straight", value: 14.45, tolerance: {abs: 0.01}}

  # --- section 2.4: chi-squared values printed in the figure titles --------------------------
  chi2.straight.x: {source: "section 2.4, 'Straight Motion Test - X PDF'", quantity: "chi-squared, straight x", value: 1.154, tolerance: {abs: 0.0005}}
  chi2.straight.y: {source: "section 2.4, 'Straight Motion Test - Y PDF'", quantity: "chi-squared, straight y", value: 0.233, tolerance: {abs: 0.0005}}
  chi2.straight.theta: {source: "section 2.4, 'Straight Motion Test - Theta PDF'", quantity: "chi-squared, straight heading", value: 2.106, tolerance: {abs: 0.0005}}
  chi2.right.pca1: {source: "section 2.4, 'Right Motion Test - X PDF with PCA'", quantity: "chi-squared, right, 1st principal component", value: 0.165, tolerance: {abs: 0.0005}}
  chi2.right.pca2: {source: "section 2.4, 'Right Motion Test - Y PDF with PCA'", quantity: "chi-squared, right, 2nd principal component", value: 0.460, tolerance: {abs: 0.0005}}
