# DCOB (§III-B): discrete actions (BF k, interval factor g), linear Q(x,a) = theta_a . phi(x).
name: dcob
intervals: null     # interval factors g_l (null: task default; nav [0.3], humanoid [0.075, 0.1, 0.2])
trace_max: 1.0      # replacing trace (elementwise clip); .inf for accumulating traces
grad_clip: .inf     # C_maxgrad of eq. 17 (off for the linear DCOB)
norm: l2            # norm of the abbreviation distance and d_n (l2 = paper; max = reference maze)
dn_floor: eig       # footnote 1: eig = max eigenvalue of Sigma^Q (paper), std = its sqrt (reference)
abbreviate: true
abbreviate_distance: null  # null: task default (joints; crawl: state). joints ||C_p(mu) - C_p(x)|| (paper, reference DCOB-Q) or state ||mu - x|| (reference crawl DCOB, MDCOB1)
hold_first: false   # true: the first command of each action is the current position (reference trajectory generator)
