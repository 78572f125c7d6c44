"""Allow ``python -m servo_cli``."""

from servo_cli.cli import main

main()
