method:
  name: wf
  wires: 10
  u_range: 0.03
  T_wf: 0.1
  C: 0.001
  eps: 0.0001
  normalized: true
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
  tau0: 0.1
  tau_decay: 0.001
  tau_min: 1.0e-30
sweep: {}
devices: null
pad: true
cpu_devices: null
loop:
  sync_actions: true
  finish_action: false
  bootstrap_terminal: false
  select_before_update: false
  decide_fraction: 0.125
  decide_passes: 0
  microbatch: 0
