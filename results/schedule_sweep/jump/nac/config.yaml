method:
  name: nac
  norm: l2
  dn_floor: eig
  abbreviate: true
  hold_first: false
  interval_ranges:
  - - 0.05
    - 0.1
  - - 0.1
    - 0.2
  - - 0.2
    - 0.3
  Fn: 1.0
  ball_norm: null
  sigma0: 0.1
  sigma_decay: 0.001
  sigma_min: 0.01
  actor_step: 0.003
  critic_lam: 0.9
  forget: 0.9
  update_every: 50
  actor: shared
  ridge: 0.001
  critic: td
  critic_step: 0.1
  advantage_step: 0.1
  grad_clip: .inf
  trace_max: 1.0
task:
  name: jump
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
episodes: 3000
chunk: 2000
learner:
  gamma: 0.9
  lam: 0.9
  alpha0: 0.3
  alpha_decay: 0.002
  alpha_min: 0.05
  tau0: 5.0
  tau_decay: 0.001
  tau_min: 1.0e-30
sweep:
  tau0:
  - 0.5
  - 5.0
  tau_decay:
  - 0.001
  - 0.002
  - 0.004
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
