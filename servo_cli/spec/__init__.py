"""The experiment spec: its schema, how files and overrides are read and validated, its written
forms."""
