"""A third paper in a few lines: proof that a paper is a package plus TOML files, no core edit.

The "paper" is a damped double integrator, dx1 = x2, dx2 = -k x2 + u, driven by a constant
control from rest; ``toy.toml`` is its spec. ``tests/test_architecture.py`` registers ``PAPER``
(as ``servo.papers`` entry points would) and runs the spec through the unchanged core.
"""

from servo_cli.kinds.registry import Paper, Param

PAPER = Paper(
    key="toy",
    title="A damped double integrator (test paper)",
    params={
        "k": Param(2.0, "1/s", "damping of the toy model"),
        "u0": Param(1.0, "-", "the constant control"),
    },
    plants={"toy_integrator": "toy_paper.kinds:PLANT"},
    controllers={"toy_constant": "toy_paper.kinds:CONSTANT"},
    analyses={"toy_peak": "toy_paper.kinds:PEAK"},
    figures={"toy_angle": "toy_paper.kinds:ANGLE"},
    metric_units={"x1_final": "rad"},
)
