# The user guide as a static site: pip install -e ".[docs]", then mkdocs serve (or mkdocs build --strict,
# as .ci/run does). The pages are plain Markdown with relative links, readable on the repository host too.
site_name: wfjax
docs_dir: docs
nav:
  - Home: index.md
  - Concepts and the paper map: concepts.md
  - The algorithm's reference facts: algorithms.md
  - Configuration reference: configuration.md
  - Tasks: tasks.md
  - The humanoid: humanoid.md
  - Gymnasium's MuJoCo robots: gym_tasks.md
  - The library: library.md
  - Physics engines: physics.md
  - Devices, sweeps and several processes: devices.md
  - Checkpoints and evaluation: checkpoints.md
  - Live metrics (TensorBoard): live_metrics.md
  - Bad input: bad_input.md
  - Reproducing the paper's figures: reproducing.md
  - Natural actor-critic (pieces): nac.md
  - Benchmarks and tests: benchmarks.md
theme:
  name: mkdocs
validation:
  nav:
    omitted_files: warn
    not_found: warn
  links:
    not_found: warn
    anchors: warn
    unrecognized_links: warn
hooks:
  - mkdocs_hooks.py
# Links from docs/ to files outside it (../README.md, ../results/...) are checked by mkdocs_hooks.py
# and point at extra.source_url + path when it is set, else at the file in this checkout.
extra:
  source_url: ""
markdown_extensions:
  - tables
  - toc:
      permalink: true
