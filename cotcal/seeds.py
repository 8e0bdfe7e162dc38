"""Random seeds for LIGGGHTS decks: distinct primes above 10000 (what its random fixes want)."""

from __future__ import annotations

import math

import numpy as np

#: LIGGGHTS' insertion and template fixes refuse seeds <= 10000; the first prime above.
FIRST_SEED_PRIME = 10007
_PRIMES = np.zeros(0, dtype=np.int64)
#: Above this start, primes are found by trial division (a few are wanted, far out).
_TABLE_LIMIT = 50_000_000


def _primes_below(limit: int) -> np.ndarray:
    """All primes < ``limit`` (sieve of Eratosthenes)."""
    sieve = np.ones(limit, dtype=bool)
    sieve[:2] = False
    for p in range(2, math.isqrt(limit - 1) + 1):
        if sieve[p]:
            sieve[p * p::p] = False
    return np.flatnonzero(sieve)


def primes_from(start: int, count: int, skip: int = 0) -> list[int]:
    """The primes >= ``max(start, 10007)`` numbered ``skip`` … ``skip + count − 1`` (from a table grown by
    doubling and kept: a campaign asks for thousands of seed blocks)."""
    global _PRIMES
    start = max(start, FIRST_SEED_PRIME)
    if start > _TABLE_LIMIT:
        return _primes_by_trial(start, skip + count)[skip:]
    while True:
        first = int(np.searchsorted(_PRIMES, start)) + skip
        if first + count <= len(_PRIMES):
            return [int(p) for p in _PRIMES[first:first + count]]
        # prime gaps near n average ln n: 2·n·ln(...) past start is nearly always enough
        n = skip + count
        limit = max(2 * int(_PRIMES[-1]) if len(_PRIMES) else 0,
                    start + int(2 * n * math.log(start + n + 10)) + 100)
        _PRIMES = _primes_below(limit)


def _primes_by_trial(start: int, count: int) -> list[int]:
    out: list[int] = []
    n = start
    while len(out) < count:
        if n % 2 and all(n % p for p in range(3, math.isqrt(n) + 1, 2)):
            out.append(n)
        n += 1
    return out
