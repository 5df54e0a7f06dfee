# Plain wire-fitting (§V-B, §VI-B): U_i random over the control range, applied for T_WF seconds.
# Its options and defaults (wfjax.core.schema.WFConfig): docs/configuration.md, `wfjax-train --help method=wf`.
defaults:
  - WFConfig
  - _self_
