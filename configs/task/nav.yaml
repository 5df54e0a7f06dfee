# 2-D navigation maze (§V). Per-method values are the paper's (§V, §V-B).
name: nav
seeds: 25
episodes: 1000
chunk: 500
sync_actions: true
bf: {kind: grid, seed: 0, per_axis: 8}
env: {}
learner: {alpha0: 0.7, alpha_decay: 0.002, alpha_min: 0.0}
per_method:
  dcob: {intervals: [0.3], tau0: 0.03, tau_decay: 0.001}
  wfdcob: {interval_ranges: [[0.1, 0.5]], tau0: 0.03, tau_decay: 0.001}
  wf: {wires: 20, u_range: 0.03, tau0: 0.1, tau_decay: 0.001}
