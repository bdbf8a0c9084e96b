"""``python -m radarplan``: the command line."""

from radarplan.app.cli import entry

entry()
