method:
  name: dcob
  norm: l2
  dn_floor: eig
  abbreviate: true
  hold_first: false
  intervals:
  - 0.075
  - 0.1
  - 0.2
  abbreviate_distance: state
  grad_clip: .inf
  trace_max: 1.0
task:
  name: crawl
  env:
    gains: reference
    physics_dt: 0.001
    iterations: 4
    ls_iterations: 6
    self_collision: true
    armature: 0.0001
    friction: 100
    contact_timeconst: null
    contact_dampratio: null
    noslip_iterations: 0
    cone: elliptic
    collide_all: false
    max_time: null
bf:
  kind: file
  path: humanoid_bubble300.dat
seeds: 3
seed: 0
episodes: 500
chunk: 2000
learner:
  gamma: 0.9
  lam: 0.9
  alpha0: 0.3
  alpha_decay: 0.002
  alpha_min: 0.05
  tau0: 5.0
  tau_decay: 0.004
  tau_min: 1.0e-30
sweep:
  tau0:
  - 0.5
  - 5.0
  tau_decay:
  - 0.004
  - 0.008
  - 0.016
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
cpu_devices: 1
