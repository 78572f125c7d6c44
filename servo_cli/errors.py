"""Domain errors: the CLI turns each into a one-line message and a non-zero exit code."""


class ServoError(Exception):
    """Base of every error a user can cause or meet (bad spec, solver failure)."""


class SpecError(ServoError):
    """An experiment spec, or an override of it, is invalid."""


class SolverError(ServoError):
    """A numerical method did not converge or found no root in its bracket."""
