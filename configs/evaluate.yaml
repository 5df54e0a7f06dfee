# wfjax-evaluate / scripts/evaluate.py options (key=value as for training). Every option, its default and
# meaning: docs/configuration.md or `wfjax-evaluate --help` (defined in wfjax.core.schema.EvalConfig).
defaults:
  - evaluate_options
  - _self_
