# Plain wire-fitting (§V-B, §VI-B): U_i random over the control range, applied for T_WF seconds.
name: wf
wires: null         # null: task default (nav 20; humanoid 50)
C: 0.001
eps: 0.0001
grad_clip: 1.0
trace_max: .inf
T_wf: 0.1
u_range: null       # half-width of the control box U_i is drawn from (null: task default)
normalized: true    # wire controls in box-normalised units [-1, 1] (false: raw control units)
