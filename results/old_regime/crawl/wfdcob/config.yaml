method:
  name: wfdcob
  norm: l2
  dn_floor: eig
  abbreviate: true
  interval_ranges:
  - - 0.05
    - 0.1
  - - 0.1
    - 0.2
  - - 0.2
    - 0.3
  Fn: 1.0
  C: 0.001
  eps: 0.0001
  interval_unit_from: centre
  grad_clip: 1.0
  trace_max: .inf
task:
  name: crawl
  env: {}
bf:
  kind: file
  path: /work/main/wfjax/data/humanoid_em202_full.dat
seeds: 4
seed: 0
episodes: 100000
chunk: 2000
learner:
  gamma: 0.9
  lam: 0.9
  alpha0: 0.3
  alpha_decay: 0.002
  alpha_min: 0.05
  tau0: 0.05
  tau_decay: 0.004
  tau_min: 1.0e-30
sweep: {}
devices: null
pad: true
cpu_devices: null
loop:
  sync_actions: false
  finish_action: false
  bootstrap_terminal: false
  select_before_update: false
  decide_fraction: 0.25
  decide_passes: 1
  microbatch: 32
