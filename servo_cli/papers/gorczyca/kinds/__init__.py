"""Paper A's kinds, one module per family: each holds the options models a spec writes, their
metric names, and the kind objects (``servo_cli.kinds.kind``) that the paper lists.

Light on purpose (pydantic only): validating a spec imports these modules and nothing numeric;
a kind's functions import the code behind them when they are called.
"""
