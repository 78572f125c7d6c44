"""From result files to the reproduction report: the tally, REPORT.md and REPORT.html."""
