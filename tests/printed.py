"""Compare a computed value with a number printed in the paper, at the printed precision.

A printed ``-2.6232`` says the authors' value lay in [-2.62325, -2.62315]: half a unit of the
last printed digit either side. A computed value that sits on that edge (a rounding tie, as
X4^2 of Table 10 does: -2.62325) could have been printed either way, and which way its last
bits fall depends on the BLAS. So the edge is widened by ``TIE_SLACK`` of a unit: far above
float noise (~1e-15 relative), far below any real disagreement (a unit of the last digit).
"""

from __future__ import annotations

#: Share of one unit of the last printed digit that still counts as on the edge (a tie).
TIE_SLACK = 1e-6


def printed_decimals(printed: str) -> int:
    text = printed.strip().lower().split("e")[0]
    return len(text.split(".")[1]) if "." in text else 0


def rounds_to_printed(value: float, printed: str) -> bool:
    """True if ``value`` rounds to ``printed``, counting a tie on either side as a match."""
    unit = 10.0 ** (-printed_decimals(printed))
    if "e" in printed.lower():
        unit *= 10.0 ** int(printed.lower().split("e")[1])
    return abs(value - float(printed)) <= unit * (0.5 + TIE_SLACK)


def assert_printed(value: float, printed: str) -> None:
    """``value`` rounds to the printed number (half a unit of its last digit; ties match)."""
    assert rounds_to_printed(value, printed), f"{value!r} does not round to {printed}"
