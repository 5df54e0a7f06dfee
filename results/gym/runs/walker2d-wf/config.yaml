method:
  name: wf
  wires: 50
  u_range: 0.261799
  T_wf: 0.1
  C: 0.001
  eps: 0.0001
  normalized: true
  grad_clip: 1.0
  trace_max: .inf
task:
  name: walker2d
  env:
    joints: null
    kp: null
    kd: null
    clip: 1.0
    max_steps: 1000
bf:
  kind: joint_bubbles
  units: 200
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
  alpha_decay: 0.002
  alpha_min: 0.05
  tau0: 5.0
  tau_decay: 0.004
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
cpu_devices: 2
