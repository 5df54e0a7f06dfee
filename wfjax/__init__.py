"""wfjax: DCOB, WF-DCOB and wire-fitting with Peng's Q(lambda) in JAX (see README.md for the map from
the paper's equations to the modules). Layers, each importing only those before it:
:mod:`wfjax.core` (the algorithm), :mod:`wfjax.envs` (the tasks), :mod:`wfjax.train` (the compiled
loop and roll-outs), :mod:`wfjax.io` (checkpoints, run files, figures, reports) and :mod:`wfjax.cli`
(the commands)."""

__version__ = "0.1.0"
