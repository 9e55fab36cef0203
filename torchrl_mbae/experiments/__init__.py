"""The analysis tools users run on their own runs: the statistics (IQM, bootstrap CIs, the verdict rule),
learning-curve plots, seed sweeps, the equal-tuning protocol and the results report."""
