"""servo: reproduce two papers on DC servo-motor control on a simulated laboratory rig.

The Python API (``servo_cli.api``): ``servo_cli.load(exp, overrides, seed)`` gives a validated
spec, ``servo_cli.run(exp, overrides, seed)`` a ``RunResult`` with ``comparison``, ``metrics``,
``trajectories.to_pandas()``, ``plot()`` and ``write(folder)``, and ``servo_cli.sweep(exp,
vary, seeds)`` the rows and summary of a sweep. Importing the package stays
cheap: the API and its libraries load on first use.
"""

from typing import Any

__version__ = "0.1.0"
__all__ = ["RunResult", "load", "run", "sweep"]


def __getattr__(name: str) -> Any:
    if name in __all__:
        from servo_cli import api

        return getattr(api, name)
    raise AttributeError(f"module 'servo_cli' has no attribute {name!r}")


def __dir__() -> list[str]:
    """The API beside the module's own names, for ``dir()`` and tab completion."""
    return sorted({*globals(), *__all__})
