"""Experimental designs (coded units) and coded <-> natural conversion."""

from cotcal.design.coding import Factor, to_coded, to_natural
from cotcal.design.doe import (
    BOX_BEHNKEN_BLOCKS,
    box_behnken,
    design_table,
    single_factor,
    steepest_ascent,
)

__all__ = [
    "BOX_BEHNKEN_BLOCKS",
    "Factor",
    "box_behnken",
    "design_table",
    "single_factor",
    "steepest_ascent",
    "to_coded",
    "to_natural",
]
