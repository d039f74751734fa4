"""Wind: the ``WindModel`` protocol (a velocity field in time, m/s), and ``Wind``, a constant
mean plus seeded turbulence.

The turbulence is a sum of sinusoids per axis with random phases, frequencies spread
logarithmically over 0.05-5 Hz and amplitudes shaped like a Dryden velocity spectrum,
Phi(f) ~ 1 / (1 + (f / f_c)^2) with f_c = 0.5 Hz, scaled so that each axis's RMS is exactly
``gust_sigma`` m/s over a long run. It is smooth (no white noise: the controller sees a
physical gust, not a step every physics step) and repeatable from its ``seed``.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

N_TONES = 24
F_LOW_HZ, F_HIGH_HZ, F_CORNER_HZ = 0.05, 5.0, 0.5


class WindModel(Protocol):
    """What the physics reads of the air: its velocity at a time, and what it is (for the report)."""

    @property
    def calm(self) -> bool: ...

    def at(self, t: float) -> np.ndarray: ...    # (3,) m/s at time t s

    def describe(self) -> dict: ...


@dataclass(frozen=True)
class Wind:
    """``mean_m_s``: constant wind (3,), m/s; ``gust_sigma_m_s``: RMS of the turbulence per
    axis, m/s; ``seed``: its phases; ``ramp_s``: both rise linearly from calm over this many
    seconds (0: full strength from t = 0, a step)."""

    mean_m_s: tuple = (0.0, 0.0, 0.0)
    gust_sigma_m_s: float = 0.0
    seed: int = 0
    ramp_s: float = 0.0

    def __post_init__(self) -> None:
        mean = np.asarray(self.mean_m_s, dtype=float).reshape(3)
        if not np.all(np.isfinite(mean)):
            raise ValueError(f"--wind must be three finite numbers (m/s), got {list(self.mean_m_s)}")
        if not (np.isfinite(self.gust_sigma_m_s) and self.gust_sigma_m_s >= 0):
            raise ValueError(f"--gust must be a finite number >= 0 (m/s), got {self.gust_sigma_m_s}")
        if not (np.isfinite(self.ramp_s) and self.ramp_s >= 0):
            raise ValueError(f"--wind-ramp must be a finite number >= 0 (s), got {self.ramp_s}")
        object.__setattr__(self, "mean_m_s", tuple(float(v) for v in mean))
        rng = np.random.default_rng(self.seed)
        freqs = np.geomspace(F_LOW_HZ, F_HIGH_HZ, N_TONES)
        # each tone carries the spectrum's power over its share of the log-spaced band
        width = np.gradient(freqs)
        power = width / (1.0 + (freqs / F_CORNER_HZ) ** 2)
        amp = np.sqrt(2.0 * power / power.sum()) * self.gust_sigma_m_s   # RMS of the sum: sigma
        object.__setattr__(self, "_omega", 2.0 * np.pi * freqs)
        object.__setattr__(self, "_amp", amp)
        object.__setattr__(self, "_phase", rng.uniform(0.0, 2.0 * np.pi, size=(3, N_TONES)))

    @property
    def calm(self) -> bool:
        return self.gust_sigma_m_s == 0.0 and not any(self.mean_m_s)

    def at(self, t: float) -> np.ndarray:
        """Wind velocity (3,) m/s at time ``t`` s."""
        mean = np.asarray(self.mean_m_s)
        scale = min(1.0, max(t, 0.0) / self.ramp_s) if self.ramp_s > 0 else 1.0
        if self.gust_sigma_m_s == 0.0:
            return mean * scale
        return scale * (mean + (self._amp * np.sin(self._omega * t + self._phase)).sum(axis=1))

    def describe(self) -> dict:
        return {"mean_m_s": list(self.mean_m_s), "gust_sigma_m_s": self.gust_sigma_m_s,
                "gust_model": f"sum of {N_TONES} seeded sinusoids per axis, {F_LOW_HZ:g}-{F_HIGH_HZ:g} Hz, "
                              f"Dryden-shaped (corner {F_CORNER_HZ:g} Hz)",
                "seed": self.seed, "ramp_s": self.ramp_s}
