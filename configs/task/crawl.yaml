# Humanoid crawling (§VI-C; reward details: docs/humanoid.md#crawl). Learner values where the paper
# leaves them open follow the reference (alpha0 0.3, decay 0.002, floor 0.05, tau0 5, tau decay 0.004).
defaults:
  - _humanoid
  - _self_
name: crawl
episodes: 200
learner: {alpha0: 0.3, alpha_min: 0.05, tau0: 5.0, tau_decay: 0.004}  # alpha_decay 0.002: the schema default
per_method:
  dcob: {abbreviate_distance: state}  # the reference crawl agent's (results/humanoid_fidelity)
  nac: {sigma_decay: 0.004}  # σ decays as crawl's τ (tau_decay)
