# NAC over the DCOB action space (§VIII's future work; docs/nac.md): DCOB's Boltzmann choice of (BF k, interval
# range r) over Q(λ) values, its (g, q_trg) refined by a natural actor-critic (NAC-LSTD) inside eq. 13's ball.
# Its options and defaults (wfjax.core.schema.NACConfig): docs/configuration.md, `wfjax-train --help method=nac`.
defaults:
  - NACConfig
  - _self_
