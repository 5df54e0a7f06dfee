# WF-DCOB (§III-C, D): |K||I_R| wires tied to the BFs, U_i = (g_i, q_trg_i), constraints eqs. 13-15.
# Its options and defaults (wfjax.core.schema.WFDCOBConfig): docs/configuration.md, `wfjax-train --help method=wfdcob`.
defaults:
  - WFDCOBConfig
  - _self_
