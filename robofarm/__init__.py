"""The ``robofarm`` command line: one front for every component."""
