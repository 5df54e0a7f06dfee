# DCOB (§III-B): discrete actions (BF k, interval factor g), linear Q(x,a) = theta_a . phi(x).
# Its options and defaults (wfjax.core.schema.DCOBConfig): docs/configuration.md, `wfjax-train --help method=dcob`.
defaults:
  - DCOBConfig
  - _self_
