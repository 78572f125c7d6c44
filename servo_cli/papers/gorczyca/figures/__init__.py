"""Paper A's figures, drawn for the record layer (``servo_cli.record.outputs`` saves them)."""
