"""Statistics of seeprobe: outliers, normality, tests, PCA/ellipses, circular statistics,
accuracy and precision (seed definitions, ISO 9283, ISO 5725, GUM) and ISO 230-2.

The entry point is :func:`seeprobe.stats.analysis.analyze_table`.
"""
