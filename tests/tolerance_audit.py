"""Pytest plugin: list every comparison whose verdict hangs on the last bits.

``python -m pytest -p tests.tolerance_audit tests`` (``make audit-tolerances``) records each
``pytest.approx`` scalar comparison and each ``numpy.testing.assert_allclose`` call, and at the end
prints those whose measured difference lies within ``RELATIVE_MARGIN`` of the tolerance: a tie, where
another BLAS, CPU or library release can flip the verdict. It changes no verdict.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

try:  # pytest >= 9 keeps approx in its own module
    from _pytest.approx import ApproxScalar
except ImportError:  # pragma: no cover - older pytest
    from _pytest.python_api import ApproxScalar

#: A difference within this share of its tolerance counts as a tie (about 2^-33: ~30 ulps of
#: headroom lost in a few BLAS reductions still leaves the verdict standing).
RELATIVE_MARGIN = 1e-7

_near: list[tuple[float, str, str]] = []
_counts = {"approx": 0, "allclose": 0}
_current = {"nodeid": "?"}


def _record(kind: str, difference: float, tolerance: float, detail: str) -> None:
    _counts[kind] += 1
    if not (math.isfinite(difference) and math.isfinite(tolerance)) or tolerance <= 0:
        return
    margin = abs(tolerance - difference) / tolerance
    if margin <= RELATIVE_MARGIN:
        _near.append((margin, _current["nodeid"], detail))


_original_eq = ApproxScalar.__eq__


def _audited_eq(self, actual) -> bool:
    try:
        difference = abs(float(self.expected) - float(actual))
        tolerance = float(self.tolerance)
    except (TypeError, ValueError, OverflowError):
        return _original_eq(self, actual)
    _record("approx", difference, tolerance, f"approx: |{actual!r} - {self.expected!r}| vs {tolerance!r}")
    return _original_eq(self, actual)


_original_allclose = np.testing.assert_allclose


def _audited_allclose(actual, desired, rtol=1e-7, atol=0, *args, **kwargs):
    try:
        a, d = np.broadcast_arrays(np.asarray(actual, dtype=float), np.asarray(desired, dtype=float))
        difference = np.abs(a - d)
        tolerance = atol + rtol * np.abs(d)
        finite = np.isfinite(difference) & (tolerance > 0)
        if np.any(finite):
            margin = np.abs(tolerance[finite] - difference[finite]) / tolerance[finite]
            worst = int(np.argmin(margin))
            _record("allclose", float(difference[finite][worst]), float(tolerance[finite][worst]),
                    f"assert_allclose: element diff {difference[finite][worst]!r} vs {tolerance[finite][worst]!r}")
        else:
            _counts["allclose"] += 1
    except (TypeError, ValueError):  # not numbers: nothing to audit, the assertion decides
        pass
    return _original_allclose(actual, desired, rtol, atol, *args, **kwargs)


def pytest_configure(config) -> None:
    ApproxScalar.__eq__ = _audited_eq
    np.testing.assert_allclose = _audited_allclose


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_call(item):
    _current["nodeid"] = item.nodeid
    yield


def pytest_terminal_summary(terminalreporter) -> None:
    write = terminalreporter.write_line
    write(f"tolerance audit: {_counts['approx']} approx and {_counts['allclose']} assert_allclose "
          f"comparisons; {len(_near)} within {RELATIVE_MARGIN:g} of their tolerance")
    for margin, nodeid, detail in sorted(_near):
        write(f"  TIE  margin {margin:.2e}  {nodeid}  {detail}")
