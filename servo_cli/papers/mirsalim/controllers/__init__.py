"""Paper B's controllers: recursive least squares and the self-tuners built on it (Secs. 4-6)."""
