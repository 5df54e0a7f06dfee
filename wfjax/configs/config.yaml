# wfjax run configuration. The defaults live in wfjax/core/schema.py (tests/test_schema.py keeps the values
# here equal to them). A null takes the task's value (wfjax/configs/task/*.yaml: its per_method entry,
# then its own) where the task sets one, else the schema default; tasks follow the paper (§V, §VI) or,
# where the paper is silent, the reference implementation.
defaults:
  - method: wfdcob
  - task: nav
  - _self_

seeds: null        # learners trained together (vmapped) in one compiled loop (null: task default, nav 25, humanoid 10)
seed: 0            # master seed; learner s uses fold_in(PRNGKey(seed), s)
episodes: null     # episodes per learner (null: task default)
chunk: null        # scan iterations per compiled chunk (null: task default); progress updates per chunk
out: runs          # parent folder of run folders
name: null         # run folder name (null: <task>-<method>-<timestamp>)
progress: true     # tqdm progress bar
time_limit_s: null # stop training at the first chunk boundary after this many seconds (logs keep the completed episodes)
bf: null           # basis functions: null = the task's default set, or a path to a .dat file

learner:           # Peng's Q(lambda) (eq. 1) and exploration (eq. 18); null = the task's value (crawl, jump)
  gamma: 0.9
  lam: 0.9
  alpha0: null
  alpha_decay: 0.002
  alpha_min: null
  tau0: null
  tau_decay: null
  tau_min: 1.0e-30

sweep:             # lists expand into a grid x seeds trained as one batch, e.g. sweep.alpha0=[0.3,0.5,0.7]
  gamma: null
  lam: null
  alpha0: null
  alpha_decay: null
  alpha_min: null
  tau0: null
  tau_decay: null
  tau_min: null

physics: auto      # humanoid physics engine: auto (C MuJoCo when JAX's backend is the CPU, else MJX), mujoco, mjx
physics_threads: null  # C MuJoCo worker threads per CPU device (null: the cores / the run's CPU devices); results do not depend on it
devices: null      # shard the learner axis over this many local devices (null: all); see README
cpu_devices: auto  # split the CPU into this many XLA devices (auto: the core count; null: XLA's own, one device);
                   # scripts/train.py and wfjax-train, which record the count in config.yaml (resume and
                   # evaluation reuse it); results equal up to float32 rounding, bitwise for a given count
pad: true          # pad the batch to a multiple of the device count (false: reject uneven batches)
distributed:       # one process per host, the learners over every host's devices (jax.distributed; README "Several hosts")
  coordinator: null  # HOST:PORT of process 0 (null: this process alone)
  processes: null    # with HOST:PORT: the number of processes (cpu_devices= is then per process)
  process_id: null   # with HOST:PORT: this process's index, 0 .. processes - 1

checkpoint:        # orbax checkpoints of the whole carry in <run dir>/checkpoints (at chunk boundaries)
  enabled: true
  every_episodes: 250  # save when the slowest learner has passed another multiple of N episodes (0/null: off)
  every_chunks: null   # or every M chunks (0/null: off)
  keep: 3              # keep the last K checkpoints (null: all); a final one and one on Ctrl-C are always written
  min_interval_s: 30   # a due periodic checkpoint waits until S seconds after the last one (0: never waits)
log:               # live metrics (may change on resume; docs/live_metrics.md)
  tensorboard: false     # TensorBoard event files in the run folder at every chunk boundary (needs wfjax[tensorboard])
  progress_every_s: 10   # when stderr is not a terminal: one plain progress line every S seconds (0: every chunk)
resume: null       # a run folder: continue it from its latest checkpoint (its config.yaml is used; see README)
overwrite: false   # an existing run folder <out>/<name> is refused (use resume= or another name=); true: clear it first
on_nonfinite: stop # a learner's non-finite update: stop the run (exit 3), or drop that learner and train the others on

loop:
  sync_actions: null          # null: task default (nav true, humanoid false)
  finish_action: false        # reference: keep running the action after the episode ends
  bootstrap_terminal: false   # reference: bootstrap from V(x') at terminal states too
  select_before_update: false # reference: choose the next action with the pre-update parameters
  decide_fraction: 0.125      # per-step schedule: decision slots per pass, as a fraction of the learners
  decide_passes: 0            # per-step schedule: passes of slots per control step (0: until none waits)
  microbatch: auto            # learners run in consecutive chunks of at most this many (0: off; auto:
                              # 32 for the MJX humanoid on the CPU, where XLA deadlocks on larger batches)
