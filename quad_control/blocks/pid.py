"""Discrete PI and filtered-D blocks of paper 000, vectorised over axes.

For each axis (sampling time t_s):

    PI(z) = k_p + k_i t_s / (z - 1)             acts on the error e
    D(z)  = k_d N (z - 1) / (z - 1 + N t_s)     acts on the measured signal y

    u = PI(z) e - D(z) y

State-space realisation used everywhere (nodes, in-process loop and the AW linearisation):

    integ+ = integ + k_i t_s e                  (so u[k] uses the sum of e up to k-1)
    filt+  = filt + N t_s (y - filt)            (first-order low-pass of y; requires N t_s <= 1)
    u      = k_p e + integ - k_d N (y - filt)

Check: filt = N t_s / (z - 1 + N t_s) y, hence y - filt = (z - 1)/(z - 1 + N t_s) y. The block
state is ``[integ (n), filt (n)]``; an anti-windup filter adds its v_x to it after the update
(x_c+ = A_c x_c + B_c y + v_x, paper 000 (15)) with :meth:`PIDBlock.inject`, called after
:meth:`PIDBlock.update` of the same sample (v_x depends on q_X, which the mixer computes from
this sample's output).
"""

from __future__ import annotations

import numpy as np

from quad_control.blocks.statespace import DiscreteStateSpace
from quad_sim.validation import InputError, check_range, check_vector


class PIDBlock:
    """PI on the error plus filtered D on the measurement, for ``n`` independent axes.

    Parameters
    ----------
    kp, ki, kd : array_like (n,)
        Proportional, integral and derivative gains (units: output per error unit, per
        error unit-second, per measurement unit per second).
    n_filter : array_like (n,)
        Derivative filter bandwidth N [rad/s]; ``N * ts`` must lie in (0, 1].
    ts : float
        Sampling time [s].
    name : str
        Used in error messages.
    """

    def __init__(self, kp, ki, kd, n_filter, ts: float, name: str = "pid") -> None:
        self.name = name
        self.ts = check_range(f"{name}.ts", ts, 0.0, 1.0, lo_open=True)
        self.kp = check_vector(f"{name}.kp", kp, None, 0.0, 1e6)
        n = self.kp.size
        self.ki = check_vector(f"{name}.ki", ki, n, 0.0, 1e6)
        self.kd = check_vector(f"{name}.kd", kd, n, 0.0, 1e6)
        self.n_filter = check_vector(f"{name}.n_filter", n_filter, n, 0.0, 1e9)
        for i, N in enumerate(self.n_filter):
            if not 0.0 < N * self.ts <= 1.0:
                raise InputError(
                    f"{name}.n_filter[{i}]: {N} gives N*ts = {N * self.ts:.4g}, allowed (0, 1] "
                    f"(N in (0, {1.0 / self.ts:.6g}] at ts = {self.ts})"
                )
        self.n = n
        self.integ = np.zeros(n)
        self.filt = np.zeros(n)
        self._kdN = self.kd * self.n_filter
        self._Nts = self.n_filter * self.ts
        self._kits = self.ki * self.ts

    @property
    def state(self) -> np.ndarray:
        """Block state ``[integ, filt]`` (2n,)."""
        return np.concatenate([self.integ, self.filt])

    @state.setter
    def state(self, value: np.ndarray) -> None:
        v = np.asarray(value, dtype=float)
        self.integ = v[: self.n].copy()
        self.filt = v[self.n :].copy()

    def reset(self, measurement: np.ndarray | None = None) -> None:
        """Zero the integrators; the D filter starts at ``measurement`` (no initial kick)."""
        self.integ = np.zeros(self.n)
        self.filt = np.zeros(self.n) if measurement is None else np.array(measurement, float)

    def output(self, error: np.ndarray, measurement: np.ndarray) -> np.ndarray:
        """u[k] from the current state (no state change)."""
        return self.kp * error + self.integ - self._kdN * (measurement - self.filt)

    def advance(self, error: np.ndarray, measurement: np.ndarray,
                dt: float | None = None) -> None:
        """State update to k+1 (without anti-windup injection). ``dt`` [s]: the time until the
        next sample when it is not ``ts`` (a skipped tick): the integrator then adds
        k_i dt e and the filter moves by min(N dt, 1) of its error."""
        if dt is None or dt == self.ts:
            kits, nts = self._kits, self._Nts
        else:
            dt = check_range(f"{self.name}.dt", dt, 0.0, 10.0, lo_open=True)
            kits, nts = self.ki * dt, np.minimum(self.n_filter * dt, 1.0)
        self.integ = self.integ + kits * error
        self.filt = self.filt + nts * (measurement - self.filt)

    def _float_gains(self) -> tuple[list[float], ...]:
        """(kp, k_d N, k_i t_s, N t_s) as lists of floats, rebuilt when a gain array is
        replaced (:meth:`set_gains`)."""
        kp, kdN, kits, nts = self.kp, self._kdN, self._kits, self._Nts
        cached = self.__dict__.get("_fg")
        if cached is None or not (cached[0] is kp and cached[1] is kdN and cached[2] is kits
                                  and cached[3] is nts):
            cached = self._fg = (kp, kdN, kits, nts, tuple(a.tolist() for a in
                                                           (kp, kdN, kits, nts)))
        return cached[4]

    def update(self, error: np.ndarray, measurement: np.ndarray,
               dt: float | None = None) -> np.ndarray:
        """u[k] = output(...), then advance the state (see :meth:`advance`). Returns u[k].

        Float arrays of the block's size at the nominal step take a path on Python floats
        (the same operations in the same order as the array expressions: bit for bit)."""
        n = self.n
        if ((dt is None or dt == self.ts) and type(error) is np.ndarray
                and type(measurement) is np.ndarray and error.shape == (n,)
                and measurement.shape == (n,) and error.dtype == np.float64
                and measurement.dtype == np.float64 and self.integ.shape == (n,)
                and self.filt.shape == (n,)):
            kp, kdN, kits, nts = self._float_gains()
            e, y = error.tolist(), measurement.tolist()
            ig, fl = self.integ.tolist(), self.filt.tolist()
            u = [a * x + i - d * (m - f)
                 for a, x, i, d, m, f in zip(kp, e, ig, kdN, y, fl, strict=True)]
            self.integ = np.array([i + a * x for i, a, x in zip(ig, kits, e, strict=True)])
            self.filt = np.array([f + b * (m - f)
                                  for f, b, m in zip(fl, nts, y, strict=True)])
            return np.array(u)
        u = self.output(error, measurement)
        self.advance(error, measurement, dt)
        return u

    def set_gains(self, other: PIDBlock) -> None:
        """Take the gains of ``other`` (same size and ts), keeping this block's state."""
        if other.n != self.n or other.ts != self.ts:
            raise InputError(f"{self.name}: new gains for {other.n} axes at ts {other.ts}, "
                             f"this block has {self.n} at {self.ts}")
        for k in ("kp", "ki", "kd", "n_filter", "_kdN", "_Nts", "_kits"):
            setattr(self, k, getattr(other, k))

    def linear_model(self) -> DiscreteStateSpace:
        """The block as a discrete system at ``ts``: state ``[integ, filt]``, inputs
        ``[e (n), y (n)]``, output u (n) (exactly :meth:`update`)."""
        n, Z, Id = self.n, np.zeros((self.n, self.n)), np.eye(self.n)
        A = np.block([[Id, Z], [Z, np.diag(1.0 - self._Nts)]])
        B = np.block([[np.diag(self._kits), Z], [Z, np.diag(self._Nts)]])
        C = np.block([[Id, np.diag(self._kdN)]])
        D = np.block([[np.diag(self.kp), -np.diag(self._kdN)]])
        assert A.shape == (2 * n, 2 * n)
        return DiscreteStateSpace(A, B, C, D, self.ts)

    def inject(self, v_x: np.ndarray) -> None:
        """Add the anti-windup state correction v_x (2n,) = [d integ, d filt]."""
        self.integ = self.integ + v_x[: self.n]
        self.filt = self.filt + v_x[self.n :]
