"""servo: reproduce two papers on DC servo-motor control on a simulated laboratory rig."""

__version__ = "0.1.0"
