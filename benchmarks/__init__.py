"""Benchmarks and studies of a checkout (not part of the installed package): run each from the
repository root as ``python -m benchmarks.<name> ...`` (``python scripts/bench.py`` wraps
:mod:`benchmarks.bench`); each module's docstring gives its command and what it writes."""
