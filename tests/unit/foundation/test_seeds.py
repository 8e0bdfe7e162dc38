"""Seeds: distinct primes above 10000, the same from the sieve table and by trial division."""

from cotcal.seeds import _primes_by_trial, primes_from


def test_table_and_trial_division_agree_and_skip_counts_primes():
    assert primes_from(10_000, 50) == _primes_by_trial(10_007, 50)
    assert primes_from(10_007, 5, skip=45) == primes_from(10_007, 50)[45:]
    far = primes_from(60_000_000, 4)  # past the table: trial division
    assert far == _primes_by_trial(60_000_000, 4) and far[0] >= 60_000_000


def test_large_replicate_blocks_stay_distinct():
    blocks = [tuple(primes_from(10_007, 20, skip=r * 20)) for r in (0, 1, 19_999, 20_000, 40_000)]
    flat = [p for b in blocks for p in b]
    assert len(set(flat)) == len(flat) and max(flat) < 2**31
