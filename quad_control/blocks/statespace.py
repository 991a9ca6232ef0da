"""Discrete-time state-space systems, named as python-control and scipy.signal name them.

    x[k+1] = A x[k] + B u[k]
    y[k]   = C x[k] + D u[k]          sample time dt [s]

:class:`DiscreteStateSpace` is plain data (validated, immutable) with the sizes
``nstates`` / ``ninputs`` / ``noutputs`` and ``dt``; :meth:`DiscreteStateSpace.to_control`
gives the ``control.StateSpace`` for analysis (python-control is imported only there).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from quad_sim.validation import InputError


def _matrix(name: str, value, shape: tuple[int | None, int | None]) -> np.ndarray:
    m = np.atleast_2d(np.asarray(value, dtype=float))
    if m.ndim != 2:
        raise InputError(f"{name}: expected a matrix, got {m.ndim} dimensions")
    for axis, n in enumerate(shape):
        if n is not None and m.shape[axis] != n:
            raise InputError(f"{name}: shape {m.shape}, expected {shape} (None = any)")
    if not np.isfinite(m).all():
        raise InputError(f"{name}: entries must be finite")
    return m


@dataclass(frozen=True)
class DiscreteStateSpace:
    """(A, B, C, D) at sample time ``dt`` [s]; shapes are checked on construction."""

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    dt: float

    def __post_init__(self) -> None:
        A = np.zeros((0, 0)) if np.size(self.A) == 0 else _matrix("A", self.A, (None, None))
        n = A.shape[0]
        if A.shape != (n, n):
            raise InputError(f"A: shape {A.shape}, must be square")
        D = _matrix("D", self.D, (None, None))
        B = np.zeros((n, D.shape[1])) if n == 0 else _matrix("B", self.B, (n, D.shape[1]))
        C = np.zeros((D.shape[0], n)) if n == 0 else _matrix("C", self.C, (D.shape[0], n))
        if not (isinstance(self.dt, int | float) and self.dt > 0 and np.isfinite(self.dt)):
            raise InputError(f"dt: {self.dt!r}, allowed a finite sample time > 0 [s]")
        for k, v in (("A", A), ("B", B), ("C", C), ("D", D)):
            object.__setattr__(self, k, v)
        object.__setattr__(self, "dt", float(self.dt))

    @property
    def nstates(self) -> int:
        return self.A.shape[0]

    @property
    def ninputs(self) -> int:
        return self.D.shape[1]

    @property
    def noutputs(self) -> int:
        return self.D.shape[0]

    def output(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """y[k] = C x + D u."""
        return self.C @ x + self.D @ u

    def next_state(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """x[k+1] = A x + B u."""
        return self.A @ x + self.B @ u

    def to_control(self):
        """The same system as a ``control.StateSpace`` (python-control)."""
        import control

        return control.ss(self.A, self.B, self.C, self.D, self.dt)

    def to_dict(self) -> dict:
        """Plain lists (for YAML design files)."""
        return {"A": self.A.tolist(), "B": self.B.tolist(), "C": self.C.tolist(),
                "D": self.D.tolist(), "dt": self.dt}

    @classmethod
    def from_dict(cls, data: dict, source: str = "state space") -> DiscreteStateSpace:
        missing = [k for k in ("A", "B", "C", "D", "dt") if k not in data]
        if missing:
            raise InputError(f"{source}: missing key(s) {missing}")
        try:
            return cls(data["A"], data["B"], data["C"], data["D"], data["dt"])
        except InputError as exc:
            raise InputError(f"{source}: {exc}") from None
