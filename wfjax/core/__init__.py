"""The algorithm, independent of any task, run or file: basis functions (NGnet), wire-fitting,
cubic trajectories, the action sets (DCOB, WF-DCOB, wire-fitting), Peng's Q(λ), the typed config
sections they are built from (:mod:`.schema`) and micro-batched vmapping. Imports nothing else of
wfjax."""
