# scripts/evaluate.py options (wfjax.core.schema.EvalConfig holds the defaults; key=value as for training)
run: null           # the run folder to evaluate (required)
step: latest        # checkpoint step, or latest (the latest readable one); list_checkpoints=true lists them
episode: null       # instead of step: the first checkpoint at or after this episode (of the slowest learner)
list_checkpoints: false  # print the checkpoints with the episodes each holds, and exit
episodes: 10        # evaluation episodes per learner
boltzmann: false    # also the Boltzmann policy at each learner's temperature (eq. 18)
seed: 0             # evaluation seed
max_steps: null     # control steps per episode (null: the env's episode length)
video: null         # humanoid: a video and frame strip of this learner's greedy episode
video_format: gif   # gif or mp4
fps: 50
pictures: true      # maze: eval-map.png with every learner's greedy path
