# Gymnasium's hopper (its v5 environment's model, reward terms, termination and 1000-step limit;
# docs/gym_tasks.md). Needs the optional extra: pip install 'wfjax[gym]'. DCOB drives every motorised
# joint through the PD law of wfjax/envs/mujoco_task.py (task.env: wfjax.envs.options.MujocoTaskOptions); PD gains and DCOB intervals: results/gym_pd;
# learner values are the humanoid's (not yet tuned).
defaults:
  - MujocoTaskOptions
  - _self_
name: hopper
seeds: 10
chunk: 2000
sync_actions: false
bf: {kind: joint_bubbles, units: 100, seed: 0, margin: 0.1}  # repulsion-packed centres in the driven joints' range box
learner: {alpha0: 0.3, alpha_min: 0.05, tau0: 5.0, tau_decay: 0.004}
per_method:
  dcob: {intervals: [0.2, 0.4, 0.8]}  # [s/rad]: the humanoid's 0.075-0.2 are too fast to follow (results/gym_pd)
  wfdcob: {interval_ranges: [[0.1, 0.2], [0.2, 0.4], [0.4, 0.8]]}  # the same span (not measured)
  wf: {wires: 50, u_range: 0.261799}
