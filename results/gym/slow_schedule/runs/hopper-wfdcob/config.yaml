method:
  name: wfdcob
  norm: l2
  dn_floor: eig
  abbreviate: true
  hold_first: false
  interval_ranges:
  - - 0.1
    - 0.2
  - - 0.2
    - 0.4
  - - 0.4
    - 0.8
  Fn: 1.0
  C: 0.001
  eps: 0.0001
  interval_unit_from: centre
  project_norm: null
  grad_clip: 1.0
  trace_max: .inf
task:
  name: hopper
  env:
    joints: null
    kp: null
    kd: null
    clip: 1.0
    max_steps: 1000
bf:
  kind: joint_bubbles
  units: 100
  seed: 0
  margin: 0.1
seeds: 10
seed: 0
episodes: 125000
chunk: 2000
learner:
  gamma: 0.9
  lam: 0.9
  alpha0: 0.3
  alpha_decay: 0.0001
  alpha_min: 0.05
  tau0: 5.0
  tau_decay: 0.00025
  tau_min: 1.0e-30
sweep: {}
devices: null
pad: true
physics: mujoco
physics_threads: 1
loop:
  sync_actions: false
  finish_action: false
  bootstrap_terminal: false
  select_before_update: false
  decide_fraction: 0.125
  decide_passes: 0
  microbatch: 0
env_steps: 1000000
cpu_devices: 5
