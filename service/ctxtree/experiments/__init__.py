"""The comparison of Section V: the runner, the baselines, both evaluation protocols, the
statistics, the analysis of stored episodes, the report and its plots."""
