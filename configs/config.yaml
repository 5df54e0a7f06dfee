# wfjax training configuration: the default method and task. Every option, its default and meaning:
# docs/configuration.md, or `wfjax-train --help [task=T method=M]` (the values a task and method resolve
# to); the defaults are defined once, in wfjax/core/schema.py and wfjax/envs/options.py, and
# `wfjax_options` below holds their keys. A value is the first of: the command line (or a key set in this
# file, below `defaults`), the task's per_method entry (configs/task/*.yaml), the task's own value, the
# default.
defaults:
  - wfjax_options
  - method: wfdcob
  - task: nav
  - _self_
