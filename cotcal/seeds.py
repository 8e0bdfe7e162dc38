"""Random seeds for LIGGGHTS decks: distinct primes above 10000 (what its random fixes want)."""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np

#: LIGGGHTS' insertion and template fixes refuse seeds <= 10000; the first prime above.
FIRST_SEED_PRIME = 10007
#: Seeds are C ints in LIGGGHTS.
MAX_SEED = 2**31 - 1
#: Numbers per seed slot in a replicate's window: primes below 2^31 are at least 1 in 21.5, so a
#: window of 65 numbers per wanted seed holds ~3× as many primes as wanted.
WINDOW_PER_SEED = 65


@lru_cache(maxsize=1)
def _base_primes() -> np.ndarray:
    """Primes up to sqrt(2^31): enough to sieve any window of seeds."""
    limit = math.isqrt(MAX_SEED) + 1
    sieve = np.ones(limit + 1, dtype=bool)
    sieve[:2] = False
    for p in range(2, math.isqrt(limit) + 1):
        if sieve[p]:
            sieve[p * p::p] = False
    return np.flatnonzero(sieve)


def primes_in(lo: int, hi: int) -> np.ndarray:
    """All primes in [lo, hi) (a segmented sieve: cost ∝ hi − lo, whatever lo is)."""
    lo = max(lo, 2)
    if hi <= lo:
        return np.zeros(0, dtype=np.int64)
    if hi > MAX_SEED + 1:
        raise ValueError(f"seed window [{lo}, {hi}) passes 2^31")
    window = np.ones(hi - lo, dtype=bool)
    for p in _base_primes():
        if p * p >= hi:
            break
        first = max(p * p, -(-lo // p) * p)
        window[first - lo::p] = False
    return lo + np.flatnonzero(window)


def primes_from(start: int, count: int) -> list[int]:
    """The first ``count`` primes >= ``max(start, 10007)``."""
    start = max(start, FIRST_SEED_PRIME)
    span = max(64, count * WINDOW_PER_SEED)
    found = primes_in(start, start + span)
    while len(found) < count:
        span *= 2
        found = primes_in(start, start + span)
    return [int(p) for p in found[:count]]


def seed_block(index: int, count: int) -> list[int]:
    """``count`` distinct primes for block ``index``, never shared with another block: the first
    primes of the window ``[10007 + index·W, 10007 + (index+1)·W)``, W = 65·count."""
    if index < 0:
        raise ValueError(f"seed block index must be >= 0, found {index}")
    width = WINDOW_PER_SEED * count
    lo = FIRST_SEED_PRIME + index * width
    found = primes_in(lo, lo + width)
    if len(found) < count:  # ~3× the primes needed are expected; far below means a bug
        raise ValueError(f"only {len(found)} primes in seed window {lo}…{lo + width}")
    return [int(p) for p in found[:count]]
