# Published values of the KUKA youBot study (seed 001_191359af99f4f73f.txt, Task 4), transcribed
# from the seed with their table/figure. No raw data was published: the Welch tables are audited
# from their own numbers (statcheck-style), the accuracy and precision tables against their own
# formulas where another table allows it, and protocols/youbot-pick-place.yaml is run on the
# simulated arm to show the analysis done right (Table 9: one frame against the 50-frame mean).
study: see-youbot
title: "KUKA youBot pick and place: Welch tables (Figs. 37-39), accuracy/precision (Tables 3-8), Table 9"
seed: 001_191359af99f4f73f.txt
data:
  raw: "none published (the seed's section 4.3 reads per-sample CSV files that are not available)"
parameters:
  n_per_group: 20            # 20 samples per object and pose (section 4.1, Table 9's procedure)
  seed_alpha: 0.03           # section 4.5.1: "if the p-value is no smaller than 0.03 then we reject"
  alphas: [0.03, 0.05]       # decisions restated with the correct rule, reject iff p <= alpha
  holm_family: all           # Holm over the 27 printed tests together (also per figure in notes)
  simulation:
    protocol: protocols/youbot-pick-place.yaml
    overrides: []            # tests pass e.g. ["repeats=6"]
    table9_condition: large-left
    table9_seed: 9           # numpy Generator seed for the random single frame of each sample
computations:
  statcheck: >-
    from the printed t and n = 20 per group: two-sided p = 2 sf(|t|, df) (scipy.stats.t) for every
    df Welch allows, 19 (one variance dominates) to 38 (equal variances, Student); the printed p
    is reproduced when its rounding interval (half a unit of its last printed digit: "0.00E+00"
    means p < 0.005) meets that range, else inconsistent
  decision: >-
    published: the seed's decision, its own rule (reject iff printed p >= 0.03); recomputed: the
    correct rule, reject iff p <= alpha, with p over the df range ("depends on df" when the range
    straddles alpha); Holm over the family with the conservative p (df = 19), seeprobe.stats.holm
  precision: "precision = 1/sigma (seed, section 4.4.1); checked against Table 9's sigma where both give the same case"
published:
  # --- Figs. 37-39: "Welch" t-tests (section 4.5); the printed p keeps its text
  welch.straight.small_medium.x: {source: "Fig. 37", quantity: "p-value, straight motion, small vs medium, x (m)", value: 0.00E+00, printed: "0.00E+00", t: 20.80945991}
  welch.straight.small_medium.y: {source: "Fig. 37", quantity: "p-value, straight motion, small vs medium, y (m)", value: 9.98E-01, printed: "9.98E-01", t: -7.07935476}
  welch.straight.small_medium.theta: {source: "Fig. 37", quantity: "p-value, straight motion, small vs medium, theta (degrees)", value: 9.26E-03, printed: "9.26E-03", t: -4.44472951}
  welch.straight.small_large.x: {source: "Fig. 37", quantity: "p-value, straight motion, small vs large, x (m)", value: 0.99991615, printed: "0.99991615", t: 52.49206886}
  welch.straight.small_large.y: {source: "Fig. 37", quantity: "p-value, straight motion, small vs large, y (m)", value: 0.01992778, printed: "0.01992778", t: -10.79415914}
  welch.straight.small_large.theta: {source: "Fig. 37", quantity: "p-value, straight motion, small vs large, theta (degrees)", value: 0.01385102, printed: "0.01385102", t: 1.29615955}
  welch.straight.medium_large.x: {source: "Fig. 37", quantity: "p-value, straight motion, medium vs large, x (m)", value: 1.20E-01, printed: "1.20E-01", t: 9.69534546}
  welch.straight.medium_large.y: {source: "Fig. 37", quantity: "p-value, straight motion, medium vs large, y (m)", value: 1.82E-01, printed: "1.82E-01", t: -2.54836587}
  welch.straight.medium_large.theta: {source: "Fig. 37", quantity: "p-value, straight motion, medium vs large, theta (degrees)", value: 1.52E-04, printed: "1.52E-04", t: 6.32178973}
  welch.right.small_medium.x: {source: "Fig. 38", quantity: "p-value, right motion, small vs medium, x (m)", value: 0.00E+00, printed: "0.00E+00", t: 23.28871992}
  welch.right.small_medium.y: {source: "Fig. 38", quantity: "p-value, right motion, small vs medium, y (m)", value: 5.54E-01, printed: "5.54E-01", t: -7.53390252}
  welch.right.small_medium.theta: {source: "Fig. 38", quantity: "p-value, right motion, small vs medium, theta (degrees)", value: 3.98E-01, printed: "3.98E-01", t: -4.15633123}
  welch.right.small_large.x: {source: "Fig. 38", quantity: "p-value, right motion, small vs large, x (m)", value: 0.00E+00, printed: "0.00E+00", t: 26.00155029}
  welch.right.small_large.y: {source: "Fig. 38", quantity: "p-value, right motion, small vs large, y (m)", value: 0.00E+00, printed: "0.00E+00", t: -28.01173412}
  welch.right.small_large.theta: {source: "Fig. 38", quantity: "p-value, right motion, small vs large, theta (degrees)", value: 2.51E-01, printed: "2.51E-01", t: -4.98215105}
  welch.right.medium_large.x: {source: "Fig. 38", quantity: "p-value, right motion, medium vs large, x (m)", value: 2.22E-01, printed: "2.22E-01", t: -5.1936538}
  welch.right.medium_large.y: {source: "Fig. 38", quantity: "p-value, right motion, medium vs large, y (m)", value: 0.00E+00, printed: "0.00E+00", t: -20.4420921}
  welch.right.medium_large.theta: {source: "Fig. 38", quantity: "p-value, right motion, medium vs large, theta (degrees)", value: 4.78E-01, printed: "4.78E-01", t: -1.14838279}
  welch.left.small_medium.x: {source: "Fig. 39", quantity: "p-value, left motion, small vs medium, x (m)", value: 0.00E+00, printed: "0.00E+00", t: 33.17794568}
  welch.left.small_medium.y: {source: "Fig. 39", quantity: "p-value, left motion, small vs medium, y (m)", value: 0.00E+00, printed: "0.00E+00", t: -19.28491407}
  welch.left.small_medium.theta: {source: "Fig. 39", quantity: "p-value, left motion, small vs medium, theta (degrees)", value: 4.68E-03, printed: "4.68E-03", t: -1.29581698}
  welch.left.small_large.x: {source: "Fig. 39", quantity: "p-value, left motion, small vs large, x (m)", value: 1.00E+00, printed: "1.00E+00", t: 45.89710606}
  welch.left.small_large.y: {source: "Fig. 39", quantity: "p-value, left motion, small vs large, y (m)", value: 0, printed: "0", t: -19.59110704}
  welch.left.small_large.theta: {source: "Fig. 39", quantity: "p-value, left motion, small vs large, theta (degrees)", value: 3.57E-02, printed: "3.57E-02", t: 0.83755973}
  welch.left.medium_large.x: {source: "Fig. 39", quantity: "p-value, left motion, medium vs large, x (m)", value: 0.00E+00, printed: "0.00E+00", t: 15.12312947}
  welch.left.medium_large.y: {source: "Fig. 39", quantity: "p-value, left motion, medium vs large, y (m)", value: 9.95E-01, printed: "9.95E-01", t: -1.85583028}
  welch.left.medium_large.theta: {source: "Fig. 39", quantity: "p-value, left motion, medium vs large, theta (degrees)", value: 1.17E-02, printed: "1.17E-02", t: 2.23419054}

  # --- Tables 3-5: accuracy = abs(desired - mean)/desired (section 4.4.1)
  accuracy.large.left.x: {source: "Table 3", quantity: "accuracy, large object, left, x", value: 0.77, tolerance: {abs: 0.01}}
  accuracy.large.left.y: {source: "Table 3", quantity: "accuracy, large object, left, y", value: 0.64, tolerance: {abs: 0.01}}
  accuracy.large.left.theta: {source: "Table 3", quantity: "accuracy, large object, left, theta", value: 0.81, tolerance: {abs: 0.01}}
  accuracy.large.right.x: {source: "Table 3", quantity: "accuracy, large object, right, x", value: 0.88, tolerance: {abs: 0.01}}
  accuracy.large.right.y: {source: "Table 3", quantity: "accuracy, large object, right, y", value: 0.74, tolerance: {abs: 0.01}}
  accuracy.large.right.theta: {source: "Table 3", quantity: "accuracy, large object, right, theta", value: 0.81, tolerance: {abs: 0.01}}
  accuracy.large.straight.x: {source: "Table 3", quantity: "accuracy, large object, straight, x", value: 0.81, tolerance: {abs: 0.01}}
  accuracy.large.straight.y: {source: "Table 3", quantity: "accuracy, large object, straight, y", value: 0.79, tolerance: {abs: 0.01}}
  accuracy.large.straight.theta: {source: "Table 3", quantity: "accuracy, large object, straight, theta", value: 0.78, tolerance: {abs: 0.01}}
  accuracy.medium.left.x: {source: "Table 4", quantity: "accuracy, medium object, left, x", value: 0.67, tolerance: {abs: 0.01}}
  accuracy.medium.left.y: {source: "Table 4", quantity: "accuracy, medium object, left, y", value: 0.61, tolerance: {abs: 0.01}}
  accuracy.medium.left.theta: {source: "Table 4", quantity: "accuracy, medium object, left, theta", value: 0.81, tolerance: {abs: 0.01}}
  accuracy.medium.right.x: {source: "Table 4", quantity: "accuracy, medium object, right, x", value: 0.61, tolerance: {abs: 0.01}}
  accuracy.medium.right.y: {source: "Table 4", quantity: "accuracy, medium object, right, y", value: 0.82, tolerance: {abs: 0.01}}
  accuracy.medium.right.theta: {source: "Table 4", quantity: "accuracy, medium object, right, theta", value: 0.88, tolerance: {abs: 0.01}}
  accuracy.medium.straight.x: {source: "Table 4", quantity: "accuracy, medium object, straight, x", value: 0.81, tolerance: {abs: 0.01}}
  accuracy.medium.straight.y: {source: "Table 4", quantity: "accuracy, medium object, straight, y", value: 0.91, tolerance: {abs: 0.01}}
  accuracy.medium.straight.theta: {source: "Table 4", quantity: "accuracy, medium object, straight, theta", value: 0.89, tolerance: {abs: 0.01}}
  accuracy.small.left.x: {source: "Table 5", quantity: "accuracy, small object, left, x", value: 0.88, tolerance: {abs: 0.01}}
  accuracy.small.left.y: {source: "Table 5", quantity: "accuracy, small object, left, y", value: 0.91, tolerance: {abs: 0.01}}
  accuracy.small.left.theta: {source: "Table 5", quantity: "accuracy, small object, left, theta", value: 0.66, tolerance: {abs: 0.01}}
  accuracy.small.right.x: {source: "Table 5", quantity: "accuracy, small object, right, x", value: 0.88, tolerance: {abs: 0.01}}
  accuracy.small.right.y: {source: "Table 5", quantity: "accuracy, small object, right, y", value: 0.84, tolerance: {abs: 0.01}}
  accuracy.small.right.theta: {source: "Table 5", quantity: "accuracy, small object, right, theta", value: 0.88, tolerance: {abs: 0.01}}
  accuracy.small.straight.x: {source: "Table 5", quantity: "accuracy, small object, straight, x", value: 0.88, tolerance: {abs: 0.01}}
  accuracy.small.straight.y: {source: "Table 5", quantity: "accuracy, small object, straight, y", value: 0.86, tolerance: {abs: 0.01}}
  accuracy.small.straight.theta: {source: "Table 5", quantity: "accuracy, small object, straight, theta", value: 0.81, tolerance: {abs: 0.01}}

  # --- Tables 6-8: precision = 1/sigma(actual pos) (section 4.4.1)
  precision.large.left.x: {source: "Table 6", quantity: "precision 1/sigma (1/m), large object, left, x", value: 909.09, printed: "909.09", tolerance: {abs: 0.01}}
  precision.large.left.y: {source: "Table 6", quantity: "precision 1/sigma (1/m), large object, left, y", value: 666.66, printed: "666.66", tolerance: {abs: 0.01}}
  precision.large.left.theta: {source: "Table 6", quantity: "precision 1/sigma (1/deg), large object, left, theta", value: 7.19, printed: "7.19", tolerance: {abs: 0.01}}
  precision.large.right.x: {source: "Table 6", quantity: "precision 1/sigma (1/m), large object, right, x", value: 111.11, printed: "111.11", tolerance: {abs: 0.01}}
  precision.large.right.y: {source: "Table 6", quantity: "precision 1/sigma (1/m), large object, right, y", value: 833.33, printed: "833.33", tolerance: {abs: 0.01}}
  precision.large.right.theta: {source: "Table 6", quantity: "precision 1/sigma (1/deg), large object, right, theta", value: 29.85, printed: "29.85", tolerance: {abs: 0.01}}
  precision.large.straight.x: {source: "Table 6", quantity: "precision 1/sigma (1/m), large object, straight, x", value: 909.09, printed: "909.09", tolerance: {abs: 0.01}}
  precision.large.straight.y: {source: "Table 6", quantity: "precision 1/sigma (1/m), large object, straight, y", value: 909.09, printed: "909.09", tolerance: {abs: 0.01}}
  precision.large.straight.theta: {source: "Table 6", quantity: "precision 1/sigma (1/deg), large object, straight, theta", value: 59.17, printed: "59.17", tolerance: {abs: 0.01}}
  precision.medium.left.x: {source: "Table 7", quantity: "precision 1/sigma (1/m), medium object, left, x", value: 1000, printed: "1000", tolerance: {abs: 0.01}}
  precision.medium.left.y: {source: "Table 7", quantity: "precision 1/sigma (1/m), medium object, left, y", value: 769.23, printed: "769.23", tolerance: {abs: 0.01}}
  precision.medium.left.theta: {source: "Table 7", quantity: "precision 1/sigma (1/deg), medium object, left, theta", value: 6.49, printed: "6.49", tolerance: {abs: 0.01}}
  precision.medium.right.x: {source: "Table 7", quantity: "precision 1/sigma (1/m), medium object, right, x", value: 434.78, printed: "434.78", tolerance: {abs: 0.01}}
  precision.medium.right.y: {source: "Table 7", quantity: "precision 1/sigma (1/m), medium object, right, y", value: 434.78, printed: "434.78", tolerance: {abs: 0.01}}
  precision.medium.right.theta: {source: "Table 7", quantity: "precision 1/sigma (1/deg), medium object, right, theta", value: 27.39, printed: "27.39", tolerance: {abs: 0.01}}
  precision.medium.straight.x: {source: "Table 7", quantity: "precision 1/sigma (1/m), medium object, straight, x", value: 384.61, printed: "384.61", tolerance: {abs: 0.01}}
  precision.medium.straight.y: {source: "Table 7", quantity: "precision 1/sigma (1/m), medium object, straight, y", value: 454.54, printed: "454.54", tolerance: {abs: 0.01}}
  precision.medium.straight.theta: {source: "Table 7", quantity: "precision 1/sigma (1/deg), medium object, straight, theta", value: 17.03, printed: "17.03", tolerance: {abs: 0.01}}
  precision.small.left.x: {source: "Table 8", quantity: "precision 1/sigma (1/m), small object, left, x", value: 1000, printed: "1000", tolerance: {abs: 0.01}}
  precision.small.left.y: {source: "Table 8", quantity: "precision 1/sigma (1/m), small object, left, y", value: 625, printed: "625", tolerance: {abs: 0.01}}
  precision.small.left.theta: {source: "Table 8", quantity: "precision 1/sigma (1/deg), small object, left, theta", value: 6.29, printed: "6.29", tolerance: {abs: 0.01}}
  precision.small.right.x: {source: "Table 8", quantity: "precision 1/sigma (1/m), small object, right, x", value: 500, printed: "500", tolerance: {abs: 0.01}}
  precision.small.right.y: {source: "Table 8", quantity: "precision 1/sigma (1/m), small object, right, y", value: 384.61, printed: "384.61", tolerance: {abs: 0.01}}
  precision.small.right.theta: {source: "Table 8", quantity: "precision 1/sigma (1/deg), small object, right, theta", value: 14.66, printed: "14.66", tolerance: {abs: 0.01}}
  precision.small.straight.x: {source: "Table 8", quantity: "precision 1/sigma (1/m), small object, straight, x", value: 833.33, printed: "833.33", tolerance: {abs: 0.01}}
  precision.small.straight.y: {source: "Table 8", quantity: "precision 1/sigma (1/m), small object, straight, y", value: 384.61, printed: "384.61", tolerance: {abs: 0.01}}
  precision.small.straight.theta: {source: "Table 8", quantity: "precision 1/sigma (1/deg), small object, straight, theta", value: 22.88, printed: "22.88", tolerance: {abs: 0.01}}

  # --- Table 9: standard deviation, large block, left motion (section 4.5.2), m and deg
  table9.mean50.x: {source: "Table 9", quantity: "std of the 20 samples, mean of 50 frames, x (m), large-left", value: 0.0011, tolerance: {abs: 0.00005}}
  table9.mean50.y: {source: "Table 9", quantity: "std of the 20 samples, mean of 50 frames, y (m), large-left", value: 0.0015, tolerance: {abs: 0.00005}}
  table9.mean50.theta: {source: "Table 9", quantity: "std of the 20 samples, mean of 50 frames, orientation (deg), large-left", value: 0.1390, tolerance: {abs: 0.00005}}
  table9.single.x: {source: "Table 9", quantity: "std of the 20 samples, one random frame each, x (m), large-left", value: 0.0011, tolerance: {abs: 0.00005}}
  table9.single.y: {source: "Table 9", quantity: "std of the 20 samples, one random frame each, y (m), large-left", value: 0.0033, tolerance: {abs: 0.00005}}
  table9.single.theta: {source: "Table 9", quantity: "std of the 20 samples, one random frame each, orientation (deg), large-left", value: 0.2365, tolerance: {abs: 0.00005}}
