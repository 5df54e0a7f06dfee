"""wfjax: DCOB, WF-DCOB and wire-fitting with Peng's Q(lambda) in JAX (see README.md for the map from
the paper's equations to the modules). Layers, each importing only those before it:
:mod:`wfjax.core` (the algorithm), :mod:`wfjax.envs` (the tasks), :mod:`wfjax.train` (the compiled
loop and roll-outs), :mod:`wfjax.io` (checkpoints, run files, figures, reports) and :mod:`wfjax.cli`
(the commands and the library face).

The library face (:mod:`wfjax.cli.library`, docs/library.md), imported on first use so that
``import wfjax`` stays cheap: ``wfjax.train(*overrides, out=None)`` trains as ``wfjax-train`` does
and returns a :class:`~wfjax.cli.library.Result` of arrays (the sub-package :mod:`wfjax.train` is
that callable too); ``wfjax.spec(...)`` and ``wfjax.batch(...)`` are the layers beneath it, and
``wfjax.evaluate(run_dir, ...)`` evaluates a run folder's checkpoint as ``wfjax-evaluate`` does."""

import types as _types

from . import train as _train_layer  # the layer's package alone (its modules load on use)

__version__ = "0.1.0"


class _CallableLayer(_types.ModuleType):
    """:mod:`wfjax.train`, which ``wfjax.train(...)`` also calls: :func:`wfjax.cli.library.train`."""

    def __call__(self, *overrides, **options):
        from .cli.library import train

        return train(*overrides, **options)


_train_layer.__class__ = _CallableLayer

_LIBRARY = ("spec", "batch", "evaluate", "Result")
__all__ = ["__version__", "train", *_LIBRARY]


def __getattr__(name: str):
    if name in _LIBRARY:
        from .cli import library

        return getattr(library, name)
    raise AttributeError(f"module 'wfjax' has no attribute {name!r}")
