"""A third paper in a few lines: proof that a paper is a package plus TOML files, no core edit.

The "paper" is a damped double integrator, dx1 = x2, dx2 = -k x2 + u, driven by a constant
control from rest; ``toy.toml`` is its spec. ``tests/test_architecture.py`` registers ``PAPER``
(as ``servo.papers`` entry points would) and runs the spec through the unchanged core.
"""

from servo_cli.kinds.registry import AnalysisKind, ControllerKind, Paper, Param, PlantKind

PAPER = Paper(
    key="toy",
    title="A damped double integrator (test paper)",
    params={
        "k": Param(2.0, "1/s", "damping of the toy model"),
        "u0": Param(1.0, "-", "the constant control"),
    },
    plants={"toy_integrator": PlantKind("toy_paper.kinds:plant")},
    controllers={
        "toy_constant": ControllerKind(
            options="toy_paper.kinds:ConstantSpec",
            build="toy_paper.kinds:build",
            metrics="toy_paper.kinds:metrics",
            metric_names="toy_paper.kinds:metric_names",
        )
    },
    analyses={"toy_peak": AnalysisKind("toy_paper.kinds:PeakOptions", "toy_paper.kinds:peak")},
    figures={"toy_angle": "toy_paper.kinds:figure"},
    metric_units={"x1_final": "rad"},
)
