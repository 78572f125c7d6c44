"""The papers this package reproduces, one package each (``servo_cli.kinds.registry``).

The core never imports these by name: it finds them through the ``servo.papers`` entry points.
"""
