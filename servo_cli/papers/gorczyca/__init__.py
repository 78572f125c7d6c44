"""Paper A: Gorczyca, Hajduk, Kolek, "Optimal Control of a Laboratory DC Servo Motor".

The package registers, as ``PAPER`` (entry point ``servo.papers``, key ``A``): the parameter
table (``params``) and its kinds, one line each, from the kind modules of ``kinds``: the plants
(linear, nonlinear, rig), the controllers (bang-bang, switching curve), the analyses of the
time-optimal problem in closed form (``kinds.time_optimal``), on the rig (``kinds.rig``) and by
the structural solvers of ``mse`` (``kinds.optimal``), and the figures (``kinds.figures``).
"""

from servo_cli.kinds.registry import Paper
from servo_cli.papers.gorczyca.kinds.controllers import METRIC_UNITS
from servo_cli.papers.gorczyca.params import PAPER_A

_K = "servo_cli.papers.gorczyca.kinds"

PAPER = Paper(
    key="A",
    title="Gorczyca, Hajduk, Kolek: Optimal Control of a Laboratory DC Servo Motor",
    params=PAPER_A,
    u_unit="-",
    plants={
        "linear": f"{_K}.plants:LINEAR",
        "nonlinear": f"{_K}.plants:NONLINEAR",
        "rig": f"{_K}.plants:RIG",
    },
    controllers={
        "bang_bang": f"{_K}.controllers:BANG_BANG",
        "switching_curve": f"{_K}.controllers:SWITCHING_CURVE",
    },
    analyses={
        "time_optimal": f"{_K}.time_optimal:TIME_OPTIMAL",
        "time_optimal_inverse": f"{_K}.time_optimal:TIME_OPTIMAL_INVERSE",
        "suboptimal_band": f"{_K}.time_optimal:SUBOPTIMAL_BAND",
        "model_error": f"{_K}.time_optimal:MODEL_ERROR",
        "switching_time_search": f"{_K}.rig:SWITCHING_TIME_SEARCH",
        "calibration": f"{_K}.rig:CALIBRATION",
        "readings": f"{_K}.rig:READINGS_KIND",
        "braking_bound": f"{_K}.rig:BRAKING_BOUND",
        "time_optimal_mse": f"{_K}.optimal:TIME_OPTIMAL_MSE",
        "quadratic_optimal": f"{_K}.optimal:QUADRATIC_OPTIMAL",
    },
    figures={
        "phase_plane": f"{_K}.figures:PHASE_PLANE",
        "states": f"{_K}.figures:STATES",
        "errors": f"{_K}.figures:ERRORS",
        "g_characteristic": f"{_K}.figures:G_CHARACTERISTIC",
        "switching_function": f"{_K}.figures:SWITCHING_FUNCTION",
        "time_optimal_states": f"{_K}.figures:TIME_OPTIMAL_STATES",
        "quadratic_nominal": f"{_K}.figures:QUADRATIC_NOMINAL",
        "quadratic_rig": f"{_K}.figures:QUADRATIC_RIG",
    },
    metric_units=METRIC_UNITS,
)
