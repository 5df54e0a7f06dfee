"""wfjax: DCOB, WF-DCOB and wire-fitting with Peng's Q(lambda) in JAX (see README.md for the map from
the paper's equations to the modules)."""

__version__ = "0.1.0"
