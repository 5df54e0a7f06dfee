# Humanoid crawling (§VI-C; reward details: reference_humanoid.md §3). Learner values where the paper
# leaves them open follow the reference (alpha0 0.3, decay 0.002, floor 0.05, tau0 5, tau decay 0.004).
name: crawl
seeds: 10
episodes: 200
chunk: 2000
sync_actions: false
bf: {kind: file, path: humanoid_em202_full.dat}  # EM on the full state: benchmarks/bf_dimension_study.py
env: {}
learner: {alpha0: 0.3, alpha_decay: 0.002, alpha_min: 0.05, tau0: 5.0, tau_decay: 0.004}
per_method:
  dcob: {intervals: [0.075, 0.1, 0.2]}
  wfdcob: {interval_ranges: [[0.05, 0.1], [0.1, 0.2], [0.2, 0.3]]}
  wf: {wires: 50, u_range: 0.261799}
