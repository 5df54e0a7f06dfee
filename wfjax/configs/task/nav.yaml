# 2-D navigation maze (§V). Per-method values are the paper's (§V, §V-B).
name: nav
seeds: 25
episodes: 1000
chunk: 500
sync_actions: true
bf: {kind: grid, seed: 0, per_axis: 8}
env:               # wfjax.envs.nav.Navigation options (task.env.<key>=...); defaults: paper §V / the reference
  start: [-0.8, 0.1]
  goal: [0.75, 0.0]
  goal_radius: 0.15
  max_power: 0.03    # |control| per 0.01 s step
  wind1: 0.01
  wind2: 0.08
  step_cost: -25.0   # per unit of path length
  exit_penalty: -0.5
  goal_reward: 1.0
  max_time: 100.0    # [s]
  walls: true
learner: {alpha0: 0.7, alpha_decay: 0.002, alpha_min: 0.0}
per_method:
  dcob: {intervals: [0.3], tau0: 0.03, tau_decay: 0.001}
  wfdcob: {interval_ranges: [[0.1, 0.5]], tau0: 0.03, tau_decay: 0.001}
  wf: {wires: 20, u_range: 0.03, tau0: 0.1, tau_decay: 0.001}
