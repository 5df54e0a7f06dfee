# WF-DCOB (§III-C, D): |K||I_R| wires tied to the BFs, U_i = (g_i, q_trg_i), constraints eqs. 13-15.
name: wfdcob
interval_ranges: null   # I_R (null: task default; nav [[0.1, 0.5]], humanoid [[0.05,0.1],[0.1,0.2],[0.2,0.3]])
Fn: 1.0                 # eq. 13
C: 0.001                # smoothing factor of eq. 3
eps: 0.0001             # epsilon of eq. 2
grad_clip: 1.0          # C_maxgrad of eq. 17
trace_max: .inf         # accumulating traces
norm: l2
dn_floor: eig
interval_unit_from: centre   # centre: T_f = g * dCp(x, mu_k) (paper); target: g * |q_trg - Cp x|_inf (reference)
project_norm: null           # norm of the eq. 13 ball (null: method.norm); the reference code always uses l2
abbreviate: true
hold_first: false   # true: the first command of each action is the current position (reference trajectory generator)
