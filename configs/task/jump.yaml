# Humanoid jumping (§VI-C; reward details: docs/humanoid.md#jump). Learner values where the paper
# leaves them open follow the reference (alpha0 0.3, decay 0.002, floor 0.05, tau0 5, tau decay 0.001 as the reference jump agent).
defaults:
  - _humanoid
  - _self_
name: jump
episodes: 300
learner: {alpha0: 0.3, alpha_min: 0.05, tau0: 5.0}  # alpha_decay 0.002, tau_decay 0.001: the schema defaults
