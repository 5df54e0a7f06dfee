method:
  name: nac
  norm: l2
  dn_floor: eig
  abbreviate: true
  hold_first: false
  interval_ranges:
  - - 0.1
    - 0.5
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
  name: nav
  env:
    start:
    - -0.8
    - 0.1
    goal:
    - 0.75
    - 0.0
    goal_radius: 0.15
    max_power: 0.03
    wind1: 0.01
    wind2: 0.08
    step_cost: -25.0
    exit_penalty: -0.5
    goal_reward: 1.0
    max_time: 100.0
    walls: true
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
cpu_devices: 2
