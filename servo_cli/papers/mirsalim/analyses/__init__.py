"""Paper B's analyses: each takes its options and the runs, and returns metrics and tables."""
