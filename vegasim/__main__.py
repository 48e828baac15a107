"""``python -m vegasim``."""

from vegasim.cli.main import entry

entry()
