"""Linear state-space systems, named as python-control and scipy.signal name them.

    discrete (dt > 0):    x[k+1] = A x[k] + B u[k],   y[k] = C x[k] + D u[k]   sample time dt [s]
    continuous (dt None): dx/dt  = A x + B u,         y    = C x + D u

:class:`StateSpace` is plain data (validated, immutable) with the sizes ``nstates`` /
``ninputs`` / ``noutputs`` and ``dt`` (``None``: continuous, as ``scipy.signal.StateSpace``;
python-control says ``dt = 0``); :class:`DiscreteStateSpace` is the discrete case, whose ``dt``
must be a sample time (the controllers' linear models and the rate-controller design files).
:meth:`StateSpace.to_control` gives the ``control.StateSpace`` for analysis (python-control is
imported only there). The algebra on systems (series, block diagonal, the bilinear map, order
reduction) is :mod:`quad_control.robust.lti`.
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


def _sample_time(dt) -> bool:
    return isinstance(dt, int | float) and not isinstance(dt, bool) and dt > 0 \
        and bool(np.isfinite(dt))


@dataclass(frozen=True, eq=False)
class StateSpace:
    """(A, B, C, D), continuous (``dt`` None) or discrete at sample time ``dt`` [s]; shapes
    are checked on construction (``A`` may be empty: a static gain D)."""

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    dt: float | None = None

    def __post_init__(self) -> None:
        A = np.zeros((0, 0)) if np.size(self.A) == 0 else _matrix("A", self.A, (None, None))
        n = A.shape[0]
        if A.shape != (n, n):
            raise InputError(f"A: shape {A.shape}, must be square")
        D = _matrix("D", self.D, (None, None))
        B = np.zeros((n, D.shape[1])) if n == 0 else _matrix("B", self.B, (n, D.shape[1]))
        C = np.zeros((D.shape[0], n)) if n == 0 else _matrix("C", self.C, (D.shape[0], n))
        self._check_dt()
        for k, v in (("A", A), ("B", B), ("C", C), ("D", D)):
            object.__setattr__(self, k, v)
        object.__setattr__(self, "dt", None if self.dt is None else float(self.dt))

    def _check_dt(self) -> None:
        if not (self.dt is None or _sample_time(self.dt)):
            raise InputError(f"dt: {self.dt!r}, allowed None (continuous) or a finite sample "
                             "time > 0 [s]")

    @property
    def nstates(self) -> int:
        return self.A.shape[0]

    @property
    def ninputs(self) -> int:
        return self.D.shape[1]

    @property
    def noutputs(self) -> int:
        return self.D.shape[0]

    def isdtime(self) -> bool:
        """Discrete time (python-control's name)."""
        return self.dt is not None

    def isctime(self) -> bool:
        """Continuous time (python-control's name)."""
        return self.dt is None

    def output(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """y = C x + D u."""
        return self.C @ x + self.D @ u

    def next_state(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """A x + B u: x[k+1] (discrete), dx/dt (continuous)."""
        return self.A @ x + self.B @ u

    def to_control(self):
        """The same system as a ``control.StateSpace`` (python-control; continuous: dt = 0)."""
        import control  # optional heavy dependency, for analysis only

        if self.dt is None:
            return control.ss(self.A, self.B, self.C, self.D)
        return control.ss(self.A, self.B, self.C, self.D, self.dt)

    def to_dict(self) -> dict:
        """Plain lists (for YAML design files); ``dt`` None for a continuous system."""
        return {"A": self.A.tolist(), "B": self.B.tolist(), "C": self.C.tolist(),
                "D": self.D.tolist(), "dt": self.dt}

    @classmethod
    def from_dict(cls, data: dict, source: str = "state space"):
        missing = [k for k in ("A", "B", "C", "D", "dt") if k not in data]
        if missing:
            raise InputError(f"{source}: missing key(s) {missing}")
        try:
            return cls(data["A"], data["B"], data["C"], data["D"], data["dt"])
        except InputError as exc:
            raise InputError(f"{source}: {exc}") from None


@dataclass(frozen=True, eq=False)
class DiscreteStateSpace(StateSpace):
    """A :class:`StateSpace` whose ``dt`` [s] is a sample time (required, finite, > 0)."""

    dt: float

    def _check_dt(self) -> None:
        if not _sample_time(self.dt):
            raise InputError(f"dt: {self.dt!r}, allowed a finite sample time > 0 [s]")
