"""Optimal control of paper A (Secs. 3.2 and 3.5) by a structural solver of the MSE type.

MSE is the method of monotone structural evolution (Szymkat and Korytowski, ref. [4] of paper A;
not a mean squared error): the control is parametrised by its structure (a sequence of arcs)
and their durations, and the structure evolves (arcs added or removed) while the cost decreases.

* ``state_adjoint_sweep`` (``adjoint_sweep``): one forward sweep of a bang-bang structure with
  its transition matrix, which gives the adjoint and the exact gradients.

* ``solve_time_optimal``: minimum-time control by switching-time optimisation with exact adjoint
  gradients and structural evolution (exp2), with ``time_optimal_sensitivities``.
* ``lq_gain``, ``simulate_lq``, ``solve_quadratic``: the quadratic index of Eq. (10), the LQ gain,
  the saturated LQ control and the optimal bounded control (exp5); the readings of the
  paper's S are ``servo_cli.papers.gorczyca.analyses.cost_readings``.
* ``direct_time_optimal``, ``direct_quadratic``: a plain direct method for the same problems.
"""

from servo_cli.papers.gorczyca.mse.adjoint_sweep import state_adjoint_sweep
from servo_cli.papers.gorczyca.mse.bvp import solve_structure
from servo_cli.papers.gorczyca.mse.direct import (
    DirectSolution,
    direct_quadratic,
    direct_time_optimal,
)
from servo_cli.papers.gorczyca.mse.dynamics import AffineModel, dg_smoothed, dg_static
from servo_cli.papers.gorczyca.mse.lq import (
    ClosedLoop,
    QuadraticIndex,
    cost,
    lq_gain,
    simulate_lq,
    tail_integrals,
    tail_value,
)
from servo_cli.papers.gorczyca.mse.minimum_time import (
    solve_time_optimal,
    time_optimal_sensitivities,
)
from servo_cli.papers.gorczyca.mse.quadratic import solve_quadratic
from servo_cli.papers.gorczyca.mse.solution import Arc, OptimalControl

__all__ = [
    "AffineModel",
    "Arc",
    "ClosedLoop",
    "DirectSolution",
    "OptimalControl",
    "QuadraticIndex",
    "cost",
    "dg_smoothed",
    "dg_static",
    "direct_quadratic",
    "direct_time_optimal",
    "lq_gain",
    "simulate_lq",
    "solve_quadratic",
    "solve_structure",
    "solve_time_optimal",
    "state_adjoint_sweep",
    "tail_integrals",
    "tail_value",
    "time_optimal_sensitivities",
]
