method:
  name: dcob
  norm: l2
  dn_floor: eig
  abbreviate: true
  hold_first: false
  intervals:
  - 0.1
  - 0.3
  abbreviate_distance: joints
  grad_clip: .inf
  trace_max: 1.0
task:
  name: examples.pendulum:Pendulum
  env:
    mass: 1.0
    length: 1.0
    gravity: 9.8
    damping: 0.05
    max_torque: 5.0
    kp: 20.0
    kd: 2.0
    effort_cost: 0.01
    max_turn: 2.5
    start_noise: 0.05
    max_time: 10.0
    control_dt: 0.05
    n_sub: 10
bf:
  kind: grid
  seed: 0
  per_axis: 8
  low: -1.2
  high: 1.2
  std: 0.2
seeds: 8
seed: 0
episodes: 300
chunk: 2000
learner:
  gamma: 0.9
  lam: 0.9
  alpha0: 0.3
  alpha_decay: 0.002
  alpha_min: 0.05
  tau0: 0.1
  tau_decay: 0.01
  tau_min: 1.0e-30
sweep: {}
devices: null
pad: true
physics: null
physics_threads: null
loop:
  sync_actions: true
  finish_action: false
  bootstrap_terminal: false
  select_before_update: false
  decide_fraction: 0.125
  decide_passes: 0
  microbatch: 0
cpu_devices: 1
