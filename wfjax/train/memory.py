"""The memory a compiled chunk takes at its peak, as XLA plans it (``Compiled.memory_analysis``):
its arguments (the carry), its outputs where they do not reuse the donated carry, and its scratch
(temporary) buffers. The scratch grows with the batch and with the basis set (a 20 000-unit set's
features and their gradients), which the carry estimate before compiling does not see."""

from __future__ import annotations


def compiled_peak(compiled) -> int | None:
    """Bytes a call of ``compiled`` holds at once on one device (None where XLA does not say)."""
    try:
        m = compiled.memory_analysis()
    except Exception:  # noqa: BLE001 - a backend without the analysis
        return None
    if m is None:
        return None
    out = max(int(m.output_size_in_bytes) - int(m.alias_size_in_bytes), 0)
    return int(m.argument_size_in_bytes) + out + int(m.temp_size_in_bytes)
