"""Numerics that know no paper: multi-arc collocation of boundary-value problems."""
