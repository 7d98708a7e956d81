"""Names the command line needs before any statistics is imported (scipy is slow to load)."""

#: Metric names of ``--metric`` and a protocol's ``analysis.metrics``.
ALL_METRICS = ("seed", "iso9283", "iso5725", "uncertainty", "pca", "hotelling", "iso230-2")
#: The default outlier policy (two-stage Chebyshev, per variable).
DEFAULT_POLICY = "chebyshev:0.1,0.01"
