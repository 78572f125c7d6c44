"""The ``servo`` command: parses, calls one function per command, displays; no physics, no file
format."""
