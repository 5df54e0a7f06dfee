# 2-D navigation maze (§V). The defaults of wfjax/core/schema.py are this task's values (the paper's, §V,
# §V-B: 25 seeds, 1000 episodes, synchronous actions, alpha0 0.7, tau0 0.03, ...); only what differs is here.
name: nav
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
per_method:
  wf: {tau0: 0.1}
