"""Allow ``python -m servo_cli``."""

from servo_cli.cli.main import main

main()
