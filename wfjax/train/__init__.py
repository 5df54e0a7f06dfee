"""Training and roll-outs on top of :mod:`wfjax.core` and :mod:`wfjax.envs`: the compiled semi-MDP
loop (:mod:`.trainer`), the batched policy roll-outs (:mod:`.rollout`), the host loop and its hooks,
the learner axis over devices and the process-level device setup. Writes no files."""
