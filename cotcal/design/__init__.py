"""Experimental designs (coded units) and coded <-> natural conversion.

Names are resolved lazily (PEP 562) so that importing the coding helpers does not import pandas.
"""

from __future__ import annotations

import importlib

_WHERE = {
    "Factor": "coding", "to_coded": "coding", "to_natural": "coding",
    "BOX_BEHNKEN_BLOCKS": "doe", "box_behnken": "doe", "design_table": "doe",
    "single_factor": "doe", "steepest_ascent": "doe",
}

__all__ = sorted(_WHERE)


def __getattr__(name: str):
    if name in _WHERE:
        return getattr(importlib.import_module(f"cotcal.design.{_WHERE[name]}"), name)
    raise AttributeError(f"module 'cotcal.design' has no attribute {name!r}")
