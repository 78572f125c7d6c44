"""A fresh run against the committed results: drift, cross-machine tolerances, the installed
environment."""
