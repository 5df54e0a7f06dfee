method:
  name: wfdcob
  norm: l2
  dn_floor: eig
  abbreviate: true
  interval_ranges:
  - - 0.1
    - 0.5
  Fn: 1.0
  C: 0.001
  eps: 0.0001
  interval_unit_from: centre
  grad_clip: 1.0
  trace_max: .inf
task:
  name: nav
  env: {}
bf:
  kind: grid
  seed: 0
  per_axis: 8
seeds: 25
seed: 0
episodes: 1000
chunk: 500
learner:
  gamma: 0.9
  lam: 0.9
  alpha0: 0.7
  alpha_decay: 0.002
  alpha_min: 0.0
  tau0: 0.03
  tau_decay: 0.001
  tau_min: 1.0e-30
sweep:
  alpha0:
  - 0.3
  - 0.5
  - 0.7
  - 0.9
  tau0:
  - 0.01
  - 0.03
  - 0.1
  - 0.3
devices: null
pad: true
cpu_devices: 2
loop:
  sync_actions: true
  finish_action: false
  bootstrap_terminal: false
  select_before_update: false
  decide_fraction: 0.125
  decide_passes: 0
  microbatch: 0
