"""What a run leaves on disk and shows: checkpoints, run folders and their files, summaries of the
episode logs, sweep tables, figures, videos and the reports over several runs
(``python -m wfjax.io.reporting``). Imports :mod:`wfjax.core`, :mod:`wfjax.envs` and
:mod:`wfjax.train`, never :mod:`wfjax.cli`."""
