"""Is the surrogate's uncertainty honest? Leave-one-out and held-back checks of a fitted GP.

The sequential strategy's family is built from the GP's mean and sd. A GP fitted by maximum
likelihood to a few noisy point means plus one very precise verified mean can be confidently
wrong away from its data (a cotton twin: 52.0 ± 0.7° predicted at the truth, 55.0° measured).
Before the family believes it, the GP predicts each design point's mean from the others:

- **leave-one-out** (closed form for a GP with fixed hyper-parameters, Rasmussen & Williams
  eq. 5.12): z_i = (ȳ_i − μ₋ᵢ) / sqrt(σ²₋ᵢ + s²_i), where s²_i is the point mean's own noise
  (σ²/n, measured by its replicates, plus the fitted lack-of-fit term) and σ²₋ᵢ the emulator's;
- **held-back points**: the GP refit (hyper-parameters too) without a share of the points,
  standardized errors at those.

Calibrated, z has RMS 1 and 90 % of |z| lie below 1.645. The noise of the means is measured, so
only the emulator's part is scaled: the *variance scale* c >= 1 is the smallest with
mean(r_i² / (c² σ²₋ᵢ + s²_i)) <= 1 (RMS of z equal to one); its sd is multiplied by c.
"""

from __future__ import annotations

import math

import numpy as np

Z90 = 1.6448536269514722  # two-sided 90 %
#: A variance scale past this: the emulator is wrong by many of its own sd at its own data;
#: its ranges are widened but flagged as not to be trusted.
UNTRUSTED_SCALE = 3.0
MAX_SCALE = 20.0


def loo_residuals(surrogate) -> dict[str, np.ndarray]:
    """Leave-one-out residuals of a fitted :class:`~cotcal.calibrate.surrogate.Surrogate`.

    Returns arrays (one per design point, degrees): ``residual`` ȳ_i − μ₋ᵢ, ``emulator_var``
    σ²₋ᵢ (the latent mean's variance from the other points), ``noise_var`` s²_i.
    """
    gp = surrogate.gp
    scale = float(gp._y_train_std)
    x = gp.X_train_
    k = gp.kernel_(x) + np.diag(np.atleast_1d(gp.alpha) * np.ones(len(x)))
    white = gp.kernel_.k2.noise_level
    y = (surrogate.y - float(gp._y_train_mean)) / scale
    inv = np.linalg.inv(k)
    d = np.diag(inv)
    a = inv @ y
    noise = np.atleast_1d(gp.alpha) * np.ones(len(x)) + white
    return {"residual": a / d * scale, "emulator_var": np.maximum(1 / d - noise, 0) * scale**2,
            "noise_var": noise * scale**2}


def variance_scale(residual: np.ndarray, emulator_var: np.ndarray, noise_var: np.ndarray) -> float:
    """Smallest c >= 1 with mean(r² / (c² σ²_e + s²)) <= 1 (capped at :data:`MAX_SCALE`)."""

    def msz(c):
        return float(np.mean(residual**2 / (c**2 * emulator_var + noise_var)))

    if not len(residual) or msz(1.0) <= 1:
        return 1.0
    if msz(MAX_SCALE) > 1:
        return MAX_SCALE
    lo, hi = 1.0, MAX_SCALE
    for _ in range(60):
        mid = (lo + hi) / 2
        lo, hi = (mid, hi) if msz(mid) > 1 else (lo, mid)
    return hi


def held_back(surrogate, share: float = 0.2, seed: int = 0) -> dict | None:
    """Refit without a random ``share`` of the points (at least 2), standardized errors there."""
    from cotcal.calibrate.surrogate import Surrogate

    n = len(surrogate.y)
    k = max(2, int(round(share * n)))
    if n - k < 4:
        return None
    idx = np.random.default_rng(seed).permutation(n)
    out, keep = idx[:k], idx[k:]
    model = Surrogate(surrogate.x[keep], surrogate.y[keep], surrogate.noise_var[keep], seed)
    mean, sd = model.predict(surrogate.x[out])
    z = (surrogate.y[out] - mean) / np.sqrt(sd**2 + surrogate.noise_var[out] + model.white_sd**2)
    return {"n": int(k), "z_rms": float(np.sqrt(np.mean(z**2))),
            "coverage_90": float(np.mean(np.abs(z) <= Z90))}


def check_emulator(surrogate, seed: int = 0) -> dict:
    """LOO and held-back statistics and the variance scale the family uses (module docstring)."""
    loo = loo_residuals(surrogate)
    r, ev, nv = loo["residual"], loo["emulator_var"], loo["noise_var"]
    z = r / np.sqrt(ev + nv)
    c = variance_scale(r, ev, nv)
    zc = r / np.sqrt(c**2 * ev + nv)
    worst = int(np.argmax(np.abs(z))) if len(z) else None
    return {
        "n_points": int(len(z)),
        "loo_z_rms": float(np.sqrt(np.mean(z**2))) if len(z) else math.nan,
        "loo_coverage_90": float(np.mean(np.abs(z) <= Z90)) if len(z) else math.nan,
        "loo_max_abs_z": float(abs(z[worst])) if worst is not None else math.nan,
        "variance_scale": c,
        "loo_z_rms_scaled": float(np.sqrt(np.mean(zc**2))) if len(z) else math.nan,
        "loo_coverage_90_scaled": float(np.mean(np.abs(zc) <= Z90)) if len(z) else math.nan,
        "held_back": held_back(surrogate, seed=seed),
        "trusted": bool(c <= UNTRUSTED_SCALE),
    }
