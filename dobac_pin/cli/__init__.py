"""The ``dobac-pin`` command line: the top of the layers; no library module imports it.

- :func:`main`: the entry point (``dobac-pin simulate | robots | play | sweep``).
- :mod:`.options`: the run options every simulating command shares, and what they build.
- :mod:`.scenario`: what the scenario scripts share (options, output folder, figures).
"""

from .app import Parser, UsageError, build_parser, main

__all__ = ["Parser", "UsageError", "build_parser", "main"]
