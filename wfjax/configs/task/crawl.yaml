# Humanoid crawling (§VI-C; reward details: docs/humanoid.md#crawl). Learner values where the paper
# leaves them open follow the reference (alpha0 0.3, decay 0.002, floor 0.05, tau0 5, tau decay 0.004).
name: crawl
seeds: 10
episodes: 200
chunk: 2000
sync_actions: false
bf: {kind: file, path: humanoid_bubble300.dat}  # 300 joint-angle "bubble" BFs, the reference's construction (results/humanoid_fidelity)
env:               # wfjax.envs.humanoid.Humanoid options (task.env.<key>=...)
  gains: reference   # PD gains: reference (Kp 2.5, Kd 0.08, 1.029 N m; decided by results/humanoid_fidelity) or paper (5.0, 1.6, 2.06)
  physics_dt: 0.001  # MuJoCo step [s], must divide 5 ms (results/humanoid_physics_step)
  iterations: 4      # Newton solver iterations
  ls_iterations: 6
  self_collision: true
  armature: 1.0e-4   # rotor inertia added to every hinge [kg m^2]
  friction: 100            # sliding friction of every contact (ODE reference: infinite, no slip; null: the MJCF's 2)
  contact_timeconst: null  # solref[0] of every contact [s] (null: 0.005; ODE: k 1e6 N/m, c 800 N s/m per point)
  contact_dampratio: null  # solref[1] (null: 1)
  noslip_iterations: 0     # MuJoCo no-slip solver iterations (0: off)
  cone: elliptic           # friction cone: elliptic or pyramidal (a large friction needs elliptic)
  collide_all: false       # all non-jointed link pairs collide (ODE reference) instead of the MJCF pair list
  max_time: null     # episode time limit [s] (null: 20 crawl, 5 jump)
learner: {alpha0: 0.3, alpha_min: 0.05, tau0: 5.0, tau_decay: 0.004}  # alpha_decay 0.002: the schema default
per_method:
  dcob: {intervals: [0.075, 0.1, 0.2], abbreviate_distance: state}  # the reference crawl agent's (results/humanoid_fidelity)
  wfdcob: {interval_ranges: [[0.05, 0.1], [0.1, 0.2], [0.2, 0.3]]}
  wf: {wires: 50, u_range: 0.261799}
