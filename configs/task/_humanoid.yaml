# What the humanoid tasks (crawl.yaml, jump.yaml) share. task.env: the humanoid's options,
# wfjax.envs.options.HumanoidOptions (task.env.<key>=...; docs/configuration.md).
defaults:
  - HumanoidOptions
  - _self_
seeds: 10
chunk: 2000
sync_actions: false
bf: {kind: file, path: humanoid_bubble300.dat}  # 300 joint-angle "bubble" BFs, the reference's construction (results/humanoid_fidelity)
per_method:
  dcob: {intervals: [0.075, 0.1, 0.2]}
  wfdcob: {interval_ranges: [[0.05, 0.1], [0.1, 0.2], [0.2, 0.3]]}
  wf: {wires: 50, u_range: 0.261799}
  # WF-DCOB's I_R; the incremental critic (LSTD's matrix would be 2100² per learner: docs/nac.md); σ0 and the
  # actor step the maze sweep chose (results/nac)
  nac: {interval_ranges: [[0.05, 0.1], [0.1, 0.2], [0.2, 0.3]], critic: td, sigma0: 0.1, actor_step: 0.003}
