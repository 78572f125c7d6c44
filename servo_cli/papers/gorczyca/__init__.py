"""Paper A: Gorczyca, Hajduk, Kolek, "Optimal Control of a Laboratory DC Servo Motor".

The package registers, as ``PAPER`` (entry point ``servo.papers``, key ``A``): the parameter
table (``params``), the plants (``plants``: linear, nonlinear, rig), the controllers
(``controllers``: bang-bang, switching curve), the analyses (``analyses``: time-optimal
solutions and their inverse, the suboptimal band, model errors; ``rig_analyses``:
switching-time search, calibration of the dead zone, braking bound; ``sensor_readings``: exp3's
sensor question;
``optimal_analyses``: the structural solvers of Secs. 3.2 and 3.5 in ``mse``, monotone
structural evolution) and the
figures (``figures``, ``optimal_figures``).
"""

from servo_cli.kinds.registry import AnalysisKind, ControllerKind, Paper, PlantKind
from servo_cli.papers.gorczyca.kinds import METRIC_UNITS, SETTINGS
from servo_cli.papers.gorczyca.params import PAPER_A

_M = "servo_cli.papers.gorczyca"

PAPER = Paper(
    key="A",
    title="Gorczyca, Hajduk, Kolek: Optimal Control of a Laboratory DC Servo Motor",
    params=PAPER_A,
    u_unit="-",
    plants={
        "linear": PlantKind(
            f"{_M}.loops:linear_plant",
            rig=False,
            description="linear model, Eqs. (2)-(3), ideal sensors",
        ),
        "nonlinear": PlantKind(
            f"{_M}.loops:nonlinear_plant",
            rig=False,
            description="nonlinear model, Eqs. (15)-(16), ideal sensors",
        ),
        "rig": PlantKind(
            f"{_M}.loops:nonlinear_plant",
            rig=True,
            description="nonlinear model behind the rig's effects ([rig])",
        ),
    },
    controllers={
        kind: ControllerKind(
            options=f"{_M}.kinds:{model}",
            build=f"{_M}.loops:{kind}",
            metrics=f"{_M}.loops:set_point_metrics",
            metric_names=f"{_M}.kinds:metric_names",
            settings=SETTINGS,
        )
        for kind, model in (
            ("bang_bang", "BangBangSpec"),
            ("switching_curve", "SwitchingCurveSpec"),
        )
    },
    analyses={
        kind: AnalysisKind(
            f"{_M}.kinds:{model}", f"{_M}.{module}:{function}", metric_names=f"{_M}.kinds:{names}"
        )
        for kind, model, module, function, names in (
            (
                "time_optimal",
                "TimeOptimalAnalysis",
                "analyses.runs",
                "time_optimal",
                "time_optimal_metrics",
            ),
            (
                "time_optimal_inverse",
                "TimeOptimalInverse",
                "analyses.runs",
                "time_optimal_inverse",
                "time_optimal_inverse_metrics",
            ),
            (
                "suboptimal_band",
                "SuboptimalBand",
                "analyses.runs",
                "suboptimal_band",
                "suboptimal_band_metrics",
            ),
            (
                "switching_time_search",
                "SwitchingTimeSearch",
                "analyses.rig",
                "switching_time_search",
                "search_metrics",
            ),
            ("calibration", "Calibration", "analyses.rig", "calibration", "calibration_metrics"),
            ("readings", "Readings", "analyses.sensor_readings", "readings", "readings_metrics"),
            ("braking_bound", "BrakingBound", "analyses.rig", "braking_bound", "braking_metrics"),
            ("model_error", "ModelError", "analyses.runs", "model_error", "no_metrics"),
            (
                "time_optimal_mse",
                "TimeOptimalOptions",
                "analyses.optimal",
                "time_optimal_mse",
                "time_optimal_mse_metrics",
            ),
            (
                "quadratic_optimal",
                "QuadraticOptions",
                "analyses.optimal",
                "quadratic_optimal",
                "quadratic_metrics",
            ),
        )
    },
    figures={
        "phase_plane": f"{_M}.figures.runs:plot_phase_plane",
        "states": f"{_M}.figures.runs:plot_states",
        "errors": f"{_M}.figures.runs:plot_errors",
        "g_characteristic": f"{_M}.figures.runs:plot_g",
        "switching_function": f"{_M}.figures.optimal:switching_function",
        "time_optimal_states": f"{_M}.figures.optimal:time_optimal_states",
        "quadratic_nominal": f"{_M}.figures.optimal:quadratic_nominal",
        "quadratic_rig": f"{_M}.figures.optimal:quadratic_rig",
    },
    metric_units=METRIC_UNITS,
)
