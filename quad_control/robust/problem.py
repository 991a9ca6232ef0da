"""The rate-loop design problem of one airframe: model set, C_exp, weights and the true plant.

:func:`load_problem` gathers, from files only:

* the run configuration of the airframe's reference scenario (``SCENARIOS``: the x500 flies
  ``config/experiments/paper000_step.yaml``, the tiltquad ``config/experiments/tiltquad_step.yaml``
  with its mixer ``inverse`` x ``paper001_29``, C_exp gains and 8 ms gyro delay), through
  :func:`quad_control.loop.configuration.node_parameters`, so the rate controller C_exp, the
  rate, the mixer and the IMU latency are the ones the vehicle flies with;
* the model set (``quad fit-model`` output, :func:`quad_control.ident.modelset.load_model_set`,
  refused if it was made for another airframe, C_exp or sample time): the nominal model P^
  (discrete state space at dt, torque demand [N m] -> gyro [rad/s]), the loop-shaping weights
  W1, W2 (paper 001 7.1.1), the bound gamma (38) and the dynamic overbound W_gamma (40);
* the *true* linearised plant P_o (:func:`quad_control.bench.tune_cexp.linearise`: the
  simulator's own tick map differentiated at the trim of the simulated vehicle, mixer, gyro
  delay), computed on demand (about 3 s) and cached per process.

A model set fitted with ``quad fit-model --structure diagonal`` (``structure: diagonal``) must be
block-diagonal by axis with exact zeros (refused otherwise); :func:`axis_problem` gives the
single-axis problem of one axis of it (P^_ii, the weights and C_exp of that axis, the same
gamma and W_gamma), which the per-axis design
(:func:`quad_control.robust.design.synthesize_per_axis`) solves.

Units: SI; torques [N m], rates [rad/s], frequencies [Hz] unless named ``_rad_s``.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from quad_control.blocks import StateSpace
from quad_control.config import CONFIG_DIR, load_airframe
from quad_control.fingerprint import sha256
from quad_control.ident.fit import Weights, tustin_w
from quad_control.ident.modelset import load_model_set
from quad_control.loop.configuration import node_parameters
from quad_control.loop.scenario import load_scenario
from quad_control.mixer import MixerSpec
from quad_control.rate import make_rate_controller
from quad_control.robust import lti
from quad_sim.validation import InputError

#: reference scenario of each airframe (its baseline variant gives C_exp, mixer, IMU delay)
SCENARIOS = {"x500": CONFIG_DIR / "experiments" / "paper000_step.yaml",
             "tiltquad": CONFIG_DIR / "experiments" / "tiltquad_step.yaml"}
RATE_DIR = CONFIG_DIR / "rate"
#: model structures (``quad fit-model --structure``) and the axis of each input / output
STRUCTURES = ("full", "diagonal")
AXES = [0, 1, 2]


def run_params(airframe: str) -> dict:
    """{node: flat params} of the airframe's reference scenario, baseline variant."""
    if airframe not in SCENARIOS:
        raise InputError(f"--airframe: {airframe!r}, allowed: {sorted(SCENARIOS)}")
    return node_parameters(load_scenario(SCENARIOS[airframe]), "baseline")


@dataclass
class Problem:
    """Everything a design and Table 1 need for one airframe (module docstring)."""

    airframe: str
    dt: float                     # [s] rate-loop sample time
    rate_params: dict             # flat rate_controller params of C_exp
    mixer: MixerSpec              # the vehicle's mixer (method x effectiveness)
    imu_latency_s: float
    model_path: Path
    model_sha256: str             # fingerprint_sha256 of the model file
    model_file_sha256: str        # SHA-256 of what a design depends on (model_content_sha256)
    wts: Weights
    P_hat: StateSpace             # discrete, dt
    C_exp_2dof: StateSpace        # discrete, [omega^d, omega] -> tau
    gamma: float
    W_gamma: dict                 # zeros_rad_s, poles_rad_s, gain (continuous s)
    grid_hz: np.ndarray
    structure: str = "full"       # the model set's: "full" or "diagonal" (exactly by axis)
    axis: int | None = None       # the axis of a single-axis problem (:func:`axis_problem`)
    _true: StateSpace | None = field(default=None, repr=False)

    @property
    def n_axes(self) -> int:
        """Channels of the problem: 3 (roll, pitch, yaw), or 1 for a single-axis problem."""
        return int(np.asarray(self.wts.k).size)

    @property
    def C_exp(self) -> StateSpace:
        """C_y of C_exp (feedback path, error convention: tau = -C_y omega), discrete."""
        c, m = self.C_exp_2dof, self.n_axes
        return StateSpace(c.A, -c.B[:, m:], c.C, -c.D[:, m:], c.dt)

    @property
    def P_true(self) -> StateSpace:
        """The true plant at this problem's sample time ``dt`` (the very float: 1 / (1 / dt)
        need not be dt). A single-axis problem has none: the true plant is not exactly
        decoupled, so it is checked on the assembled 3-axis controller."""
        if self.axis is not None:
            raise ValueError("P_true: a single-axis problem has no true plant (check the "
                             "assembled controller on the 3-axis problem)")
        if self._true is None:
            P = true_plant(self.airframe, self.mixer, self.imu_latency_s, 1.0 / self.dt)
            self._true = StateSpace(P.A, P.B, P.C, P.D, self.dt)
        return self._true

    def w_gamma_mag(self, freq_hz) -> np.ndarray:
        """|W_gamma(j 2 pi f)| (the dynamic bound of P_dyn (40))."""
        s = 2j * np.pi * np.asarray(freq_hz, float)
        h = np.full(s.shape, float(self.W_gamma["gain"]), complex)
        for z, p in zip(self.W_gamma["zeros_rad_s"], self.W_gamma["poles_rad_s"], strict=True):
            h *= (s / z + 1.0) / (s / p + 1.0)
        return np.abs(h)

    def dense_grid(self, n: int = 400, f_min_hz: float = 0.01) -> np.ndarray:
        """Log grid from f_min to 0.98 Nyquist, plus the identification grid [Hz]."""
        f = np.logspace(math.log10(f_min_hz), math.log10(0.49 / self.dt), n)
        return np.unique(np.concatenate([f, self.grid_hz]))

    def band_grid(self, n: int = 400, f_min_hz: float = 0.01) -> np.ndarray:
        """:meth:`dense_grid` up to the top of the identification grid (the band where the
        model set is defined and validated; Table 1's J and J_WC are taken on it) [Hz]."""
        f = self.dense_grid(n, f_min_hz)
        return f[f <= self.grid_hz.max() * (1 + 1e-12)]

    # ---- weights as state space in the Tustin variable w (continuous)
    def w1_ss(self) -> StateSpace:
        k, z1, m = self.wts.k, self.wts.z1, self.n_axes
        return StateSpace(np.zeros((m, m)), np.eye(m), np.diag(k * z1), np.diag(k))

    def w1_inv_ss(self) -> StateSpace:
        k, z1, m = self.wts.k, self.wts.z1, self.n_axes
        return StateSpace(-np.diag(z1), np.eye(m), -np.diag(z1 / k), np.diag(1.0 / k))

    def w2_ss(self) -> StateSpace:
        p, m = self.wts.p2, self.n_axes
        return StateSpace(-np.diag(p), np.eye(m), np.diag(p), np.zeros((m, m)))

    def w_of(self, freq_hz) -> np.ndarray:
        """The Tustin variable on the grid (where the weights are evaluated)."""
        return tustin_w(freq_hz, self.dt)


@functools.lru_cache(maxsize=8)
def _true_cached(airframe: str, mixer: MixerSpec, latency: float, rate_hz: float):
    from quad_control.bench.tune_cexp import linearise  # python-control: only the true plant

    P = linearise(airframe, mixer=mixer, rate_hz=rate_hz, imu_latency_s=latency)
    return lti.ss(P.A, P.B, P.C, P.D, P.dt)


def true_plant(airframe: str, mixer: MixerSpec, imu_latency_s: float,
               rate_hz: float) -> StateSpace:
    """P_o(z), 3 x 3, torque demand [N m] -> gyro [rad/s] (module docstring)."""
    return _true_cached(airframe, mixer, float(imu_latency_s), float(rate_hz))


def default_model(airframe: str) -> Path:
    return RATE_DIR / f"{airframe}_model.yaml"


def model_content_sha256(data: dict) -> str:
    """SHA-256 of what a design depends on in a model set: P^ (A, B, C, D), the weights, the
    grid, gamma and W_gamma (not comments, timings or validation details)."""
    m = data["model"]
    wg = data.get("W_gamma") or {}
    key = {"model": {k: np.round(np.asarray(m[k], float), 12).tolist() for k in "ABCD"},
           "weights": data["weights"], "grid_hz": list(data["grid_hz"]),
           "gamma": round(float(data["gamma"]), 12),
           "W_gamma": {k: wg.get(k) for k in ("gain", "zeros_rad_s", "poles_rad_s")}}
    return sha256(key)


def load_problem(airframe: str, model: str | Path | None = None) -> Problem:
    """The design problem of ``airframe`` with the model set ``model`` (default
    ``config/rate/<airframe>_model.yaml``). Refuses a model set made for another airframe,
    C_exp or sample time (naming what differs)."""
    params = run_params(airframe)
    rp = dict(params["rate_controller"])
    path = Path(model) if model else default_model(airframe)
    if not path.is_file():
        raise InputError(f"--model: no such model-set file {path} (make it with `quad identify` "
                         "and `quad fit-model`)")
    data = load_model_set(path, airframe, rp)
    dt = float(data["dt_s"])
    if abs(dt - 1.0 / float(rp["rate_hz"])) > 1e-12:
        raise InputError(f"model set {path}: dt {dt} s, the rate loop runs at "
                         f"{1.0 / float(rp['rate_hz'])} s")
    m = data["model"]
    kind = str(rp["type"])
    sub = {k[len(kind) + 1:]: v for k, v in rp.items() if k.startswith(kind + ".")}
    ctrl = make_rate_controller(kind, sub, dt, airframe=load_airframe(airframe),
                                needs_linear_model=True)
    lm = ctrl.linear_model()
    wg = data.get("W_gamma") or {"gain": data["gamma"], "zeros_rad_s": [], "poles_rad_s": []}
    structure = str(data.get("structure", "full"))
    P_hat = lti.ss(m["A"], m["B"], m["C"], m["D"], dt)
    if structure not in STRUCTURES:
        raise InputError(f"model set {path}: structure {structure!r}, allowed {STRUCTURES}")
    if structure == "diagonal" and not lti.is_block_diagonal_by_axis(P_hat, AXES, AXES):
        raise InputError(f"model set {path}: structure diagonal, but its A, B, C, D are not "
                         "block-diagonal by axis with exact zeros (roll, pitch, yaw states)")
    return Problem(
        airframe=airframe, dt=dt, rate_params=rp, mixer=MixerSpec.from_params(params["mixer"]),
        imu_latency_s=float(params["sensor_emulator"]["imu.latency"]),
        model_path=path, model_sha256=str(data["fingerprint_sha256"]),
        model_file_sha256=model_content_sha256(data),
        wts=Weights.from_dict(data["weights"]),
        P_hat=P_hat,
        C_exp_2dof=lm,
        gamma=float(data["gamma"]), W_gamma=wg,
        grid_hz=np.asarray(data["grid_hz"], float), structure=structure)


def axis_problem(prob: Problem, i: int) -> Problem:
    """The single-axis problem of axis ``i`` (0 roll, 1 pitch, 2 yaw) of a ``diagonal`` model
    set: P^_ii (its own states), the weights of axis i, C_exp's axis-i part (inputs
    [omega^d_i, omega_i]; C_exp must be exactly decoupled, as the rate PID is), the same gamma and
    W_gamma (gamma bounds sigma_max of the full 3 x 3 Delta, so |Delta_ii| too), no true plant."""
    if prob.structure != "diagonal":
        raise InputError(f"model set {prob.model_path}: structure {prob.structure!r}; a per-axis "
                         "design needs `quad fit-model --structure diagonal`")
    try:
        pb = lti.axis_blocks(prob.P_hat, AXES, AXES)
        cb = lti.axis_blocks(prob.C_exp_2dof, AXES + AXES, AXES)
    except ValueError as exc:
        raise InputError(f"per-axis design of {prob.airframe}: {exc}") from None
    w = prob.wts
    wts = Weights(*(np.asarray(getattr(w, k), float)[[i]] for k in ("k", "z1", "p2", "f_bw_hz")))
    return dataclasses.replace(
        prob, wts=wts, P_hat=lti.axis_part(prob.P_hat, pb[i], [i], [i]),
        C_exp_2dof=lti.axis_part(prob.C_exp_2dof, cb[i], [i, 3 + i], [i]), axis=i, _true=None)
