# 2-D navigation maze (§V). The defaults of wfjax/core/schema.py are this task's values (the paper's, §V,
# §V-B: 25 seeds, 1000 episodes, synchronous actions, alpha0 0.7, tau0 0.03, ...); only what differs is here.
# task.env: the maze's options, wfjax.envs.options.NavOptions (defaults: paper §V / the reference).
defaults:
  - NavOptions
  - _self_
name: nav
bf: {kind: grid, seed: 0, per_axis: 8}
per_method:
  wf: {tau0: 0.1}
