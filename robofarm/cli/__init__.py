"""The ``robofarm`` command line: parsing, printing and exit codes, one module per command
group (``cli.runs``, ``cli.study``, ...), assembled by ``cli.app``. Nothing else in robofarm
imports it: what commands do lives in the components (coordinator, experiments, analysis)."""

from robofarm.cli.app import build_parser, main

__all__ = ["build_parser", "main"]
