"""Numerics that know no paper: compiled integrators (RK4, DOP853), multi-arc collocation,
portable elementary functions and the numba glue."""
