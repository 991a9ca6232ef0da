"""Paper 001, Fig. 13 and the loop analysis behind Tables 2-3 (no ROS).

* :func:`plot_gains`: Fig. 13, the Bode magnitudes |C_ij(e^{j 2 pi f dt})| of C_exp and of the
  robust C_RP, 3 x 3 (row i: torque tau_i [N m], column j: the rate error
  omega^d_j - omega_j [rad/s]), from 0.01 Hz to Nyquist.
* :func:`attitude_loop`: the linearised attitude loop of a hovering vehicle around the *true*
  linearised rate plant P_o (``Problem.P_true``: torque demand -> gyro, with the gyro delay),
  closed by a rate controller C and the cascade's proportional attitude law
  omega^d = K_att (r - theta):

      y = P u + P_d d,   u = C (K_att (r - I y) - (y + n)),   theta = I y,   e = r - theta,

  with I(z) = dt / (z - 1) (attitude from rate), P_d(z) = z^-n_d dt / (z - 1) J^-1 (a body
  torque d [N m] on the rigid body, held over the tick, seen by the gyro n_d ticks later) and n
  gyro noise [rad/s]. With G = I + P C (K_att I + I):

      e / d = -I G^-1 P_d   [rad / N m],   e / n = I G^-1 P C   [rad / (rad/s)],
      e / r = I - I G^-1 P C K_att.

  The attitude estimate is taken as the delayed true attitude (the mo-cap corrects the gyro
  integral), and the position loop above the attitude setpoint r is left open.
* :func:`gust_torque_psd`: the one-sided power spectral density of the scenario's gust torque
  (:mod:`quad_control.loop.gusts`: a first-order Gauss-Markov sequence held over ``hold_s``).
* :func:`shortfall`: per axis, the attitude-error std [deg] the loop predicts from the gust
  torque and from the gyro noise, for both controllers, their ratio, the frequency below which
  half and 90 % of the gust-torque error energy lies, and |e / d| of both controllers there;
  :func:`plot_loop` draws |e / d| per axis with the gust torque PSD.

Units: SI; frequencies [Hz]; attitude errors [rad] unless named ``_deg``.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from quad_control.blocks import StateSpace
from quad_control.config import load_airframe
from quad_control.robust import criterion as cr
from quad_control.robust.design import loop_margins

AXES = ("roll", "pitch", "yaw")


def gains_grid(dt: float, n: int = 500, f_min_hz: float = 0.01) -> np.ndarray:
    """Log grid from ``f_min_hz`` to 0.999 Nyquist [Hz]."""
    return np.logspace(math.log10(f_min_hz), math.log10(0.4995 / dt), n)


def controller_gains(prob, C_rp: StateSpace, freq_hz=None) -> dict:
    """{freq_hz, C_exp, C_rp}: the controllers' frequency responses (K, 3, 3), error
    omega^d - omega [rad/s] -> torque [N m], on the unit circle at the rate-loop sample time."""
    f = gains_grid(prob.dt) if freq_hz is None else np.asarray(freq_hz, float)
    return {"freq_hz": f, "C_exp": cr.frf_z(prob.C_exp, f), "C_rp": cr.frf_z(C_rp, f)}


def _save(fig, path, fmt: str) -> Path:
    import matplotlib.pyplot as plt

    out = Path(path)
    if out.suffix.lstrip(".") != fmt:
        out = out.with_suffix("." + fmt)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, format=fmt, dpi=130)
    plt.close(fig)
    return out


def plot_gains(prob, C_rp: StateSpace, path, fmt: str = "png", title: str | None = None) -> Path:
    """Fig. 13 of paper 001: |C_ij| of C_exp (solid blue) and C_RP (dashed red), 3 x 3, in
    dB of N m / (rad/s). Returns the file written (suffix ``fmt``)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    g = controller_gains(prob, C_rp)
    f = g["freq_hz"]
    fig, axes = plt.subplots(3, 3, figsize=(10, 7.5), sharex=True, layout="constrained")
    floor = 1e-12
    for i in range(3):
        for j in range(3):
            ax = axes[i, j]
            for key, style, label in (("C_exp", dict(color="tab:blue", ls="-"), "C_exp"),
                                      ("C_rp", dict(color="tab:red", ls="--"), "C_RP")):
                mag = np.abs(g[key][:, i, j])
                ax.semilogx(f, 20 * np.log10(np.maximum(mag, floor)), lw=1.3, label=label,
                            **style)
            ax.grid(alpha=0.3, which="both")
            lo = min(20 * np.log10(max(np.abs(g["C_rp"][:, i, i]).min(), 1e-6)), -60)
            ax.set_ylim(max(lo, -120), None)
            if i == 0:
                ax.set_title(f"from {AXES[j]} rate error", fontsize=9)
            if j == 0:
                ax.set_ylabel(f"to {AXES[i]} torque\n|C| [dB N m/(rad/s)]", fontsize=8)
            if i == 2:
                ax.set_xlabel("frequency [Hz]")
    axes[0, 0].legend(fontsize=8)
    fig.suptitle(title or f"{prob.airframe}: rate controllers C_exp (solid) and C_RP (dashed), "
                 f"|C_ij(e^(j w dt))|, dt = {prob.dt * 1e3:g} ms", fontsize=10)
    return _save(fig, path, fmt)


# --------------------------------------------------------------------------- attitude loop
def _inertia(prob) -> np.ndarray:
    return np.asarray(load_airframe(prob.airframe).inertia, float)


def attitude_loop(prob, C: StateSpace, kp_att, freq_hz, inertia=None) -> dict:
    """The transfers of the module docstring at ``freq_hz`` (each (K, 3, 3) complex):
    ``torque`` e / d [rad / N m], ``noise`` e / n [rad / (rad/s)], ``setpoint`` e / r [-],
    ``rate`` y / d (gyro rate per body torque) [rad/s / N m]; and ``stable`` (the discrete
    rate loop on P_o)."""
    f = np.asarray(freq_hz, float)
    dt = prob.dt
    z = np.exp(2j * np.pi * f * dt)
    P = cr.frf_z(prob.P_true, f)
    Cf = cr.frf_z(C, f)
    J = _inertia(prob) if inertia is None else np.asarray(inertia, float)
    nd = math.ceil(prob.imu_latency_s / dt - 1e-9)
    K = np.diag(np.asarray(kp_att, float))
    eye = np.eye(3)
    Jinv = np.linalg.inv(J)
    out = {k: np.empty((f.size, 3, 3), complex) for k in ("torque", "noise", "setpoint", "rate")}
    for k, zk in enumerate(z):
        integ = dt / (zk - 1.0)
        Pd = zk ** (-nd) * integ * Jinv
        PC = P[k] @ Cf[k]
        G = eye + PC @ (K * integ + eye)
        Gi = np.linalg.inv(G)
        out["rate"][k] = Gi @ Pd
        out["torque"][k] = -integ * (Gi @ Pd)
        out["noise"][k] = integ * (Gi @ PC)
        out["setpoint"][k] = eye - integ * (Gi @ PC @ K)
    out["stable"] = cr.loop_stable(prob.P_true, C)[0]
    out["freq_hz"] = f
    return out


def gust_torque_psd(freq_hz, torque_std_nm, correlation_s: float, hold_s: float) -> np.ndarray:
    """One-sided PSD [(N m)^2 / Hz] (K, 3) of the held first-order Gauss-Markov gust torque
    (:mod:`quad_control.loop.gusts`): the AR(1) sequence of step ``hold_s`` and variance
    sigma^2, zero-order held. Integrates to sigma^2 over [0, inf)."""
    f = np.asarray(freq_hz, float)[:, None]
    s2 = np.asarray(torque_std_nm, float)[None, :] ** 2
    a = math.exp(-hold_s / correlation_s)
    ar = (1.0 - a * a) / np.abs(1.0 - a * np.exp(-2j * np.pi * f * hold_s)) ** 2
    return 2.0 * hold_s * s2 * ar * np.sinc(f * hold_s) ** 2


def _cum_quantile(f, dens, q: float) -> float:
    c = np.concatenate([[0.0], np.cumsum(0.5 * (dens[1:] + dens[:-1]) * np.diff(f))])
    if c[-1] <= 0:
        return float("nan")
    return float(np.interp(q * c[-1], c, f))


def _var(f, dens) -> float:
    return float(np.sum(0.5 * (dens[1:] + dens[:-1]) * np.diff(f)))


def shortfall(prob, C_rp: StateSpace, kp_att, gusts: dict | None, gyro_noise_std: float,
              n: int = 3000) -> dict:
    """Per axis, for C_exp and C_RP on the true linearised loop: the attitude-error std [deg]
    predicted from the gust torque (``gusts``: the scenario's mapping, keys
    ``torque_std_nm``, ``correlation_s``, ``hold_s``) and from white gyro noise of std
    ``gyro_noise_std`` [rad/s] per tick; their ratio C_RP / C_exp; the frequencies [Hz] below
    which 50 % and 90 % of C_exp's gust-torque error variance lies; |e / d| of both
    controllers at 0.1, 0.3, 1, 3 Hz [deg / N m]; the gain and phase margins on P_o."""
    f = np.logspace(-3, math.log10(0.4999 / prob.dt), n)
    res: dict = {"freq_hz_probe": [0.1, 0.3, 1.0, 3.0]}
    loops = {"C_exp": attitude_loop(prob, prob.C_exp, kp_att, f),
             "C_rp": attitude_loop(prob, C_rp, kp_att, f)}
    psd = (gust_torque_psd(f, gusts["torque_std_nm"], float(gusts["correlation_s"]),
                           float(gusts.get("hold_s", 0.02))) if gusts else np.zeros((f.size, 3)))
    noise_psd = 2.0 * gyro_noise_std ** 2 * prob.dt  # one-sided, white to Nyquist
    probe = np.array(res["freq_hz_probe"])
    for name, lp in loops.items():
        row = {"stable": bool(lp["stable"]),
               "margins": loop_margins(prob.P_true, C_rp if name == "C_rp" else prob.C_exp)}
        for i, a in enumerate(AXES):
            dg = np.sum(np.abs(lp["torque"][:, i, :]) ** 2 * psd, axis=1)
            dn = np.sum(np.abs(lp["noise"][:, i, :]) ** 2, axis=1) * noise_psd
            mag = np.abs(lp["torque"][:, i, i])
            row[a] = {"gust_std_deg": math.degrees(math.sqrt(_var(f, dg))),
                      "noise_std_deg": math.degrees(math.sqrt(_var(f, dn))),
                      "f50_hz": _cum_quantile(f, dg, 0.5), "f90_hz": _cum_quantile(f, dg, 0.9),
                      "noise_f50_hz": _cum_quantile(f, dn, 0.5),
                      "e_per_d_deg_per_nm": np.degrees(np.interp(probe, f, mag)).tolist(),
                      "e_per_d_peak_deg_per_nm": float(np.degrees(mag.max())),
                      "e_per_d_peak_hz": float(f[np.argmax(mag)])}
        res[name] = row
    for a in AXES:
        e, r = res["C_exp"][a], res["C_rp"][a]
        res.setdefault("ratio", {})[a] = {
            "gust": r["gust_std_deg"] / max(e["gust_std_deg"], 1e-15),
            "noise": r["noise_std_deg"] / max(e["noise_std_deg"], 1e-15),
            "e_per_d": (np.array(r["e_per_d_deg_per_nm"])
                        / np.maximum(e["e_per_d_deg_per_nm"], 1e-15)).tolist()}
    res["loops"] = loops
    res["gust_psd"] = psd
    return res


def shortfall_text(res: dict, paper: dict | None = None) -> str:
    """A plain-text table of :func:`shortfall`'s figures (``paper``: {axis: %} of Table 2)."""
    lines = ["axis   | gust-torque std [deg] C_exp / C_RP (change) | gyro-noise std [deg] "
             "C_exp / C_RP | 50 % / 90 % of gust error below [Hz] | |e/d| C_RP/C_exp at "
             + ", ".join(f"{p:g}" for p in res["freq_hz_probe"]) + " Hz | GM C_exp / C_RP"]
    for i, a in enumerate(AXES):
        e, r, q = res["C_exp"][a], res["C_rp"][a], res["ratio"][a]
        gm_e = res["C_exp"]["margins"][i]["gain_margin"]
        gm_r = res["C_rp"]["margins"][i]["gain_margin"]
        lines.append(
            f"{a:6s} | {e['gust_std_deg']:.3f} / {r['gust_std_deg']:.3f} "
            f"({100 * (q['gust'] - 1):+.0f} %"
            + (f", paper {paper[a]:+.0f} %" if paper else "") + ") | "
            f"{e['noise_std_deg']:.4f} / {r['noise_std_deg']:.4f} | "
            f"{e['f50_hz']:.2f} / {e['f90_hz']:.2f} | "
            + ", ".join(f"{x:.2f}" for x in q["e_per_d"])
            + f" | {gm_e:.2f} / {gm_r:.2f}")
    return "\n".join(lines)


def plot_loop(prob, res: dict, path, fmt: str = "png", title: str | None = None) -> Path:
    """Per axis |e / d| [deg / N m] of C_exp and C_RP (the body torque to attitude error of the
    true linearised loop) and, shaded on a second axis, the gust torque PSD."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    f = res["loops"]["C_exp"]["freq_hz"]
    fig, axes = plt.subplots(1, 3, figsize=(11, 3.4), layout="constrained")
    for i, (ax, a) in enumerate(zip(axes, AXES, strict=True)):
        for key, style, label in (("C_exp", dict(color="tab:blue", ls="-"), "C_exp"),
                                  ("C_rp", dict(color="tab:red", ls="--"), "C_RP")):
            ax.loglog(f, np.degrees(np.abs(res["loops"][key]["torque"][:, i, i])), lw=1.3,
                      label=label, **style)
        ax.set_xlim(0.05, 0.5 / prob.dt)
        ax.grid(alpha=0.3, which="both")
        ax.set_title(f"{a}: torque -> attitude error", fontsize=9)
        ax.set_xlabel("frequency [Hz]")
        ax2 = ax.twinx()
        ax2.fill_between(f, res["gust_psd"][:, i], color="0.6", alpha=0.3, lw=0)
        ax2.set_yscale("log")
        ax2.set_ylim(res["gust_psd"][:, i].max() * 1e-4, res["gust_psd"][:, i].max() * 3)
        if i == 2:
            ax2.set_ylabel("gust torque PSD [(N m)^2/Hz] (shaded)", fontsize=8)
        ax.axvline(res["C_exp"][a]["f90_hz"], color="0.4", ls=":", lw=1)
    axes[0].set_ylabel("|e / d| [deg / N m]")
    axes[0].legend(fontsize=8)
    fig.suptitle(title or f"{prob.airframe}: body torque to attitude error, true linearised "
                 "loop (dotted: 90 % of the gust error energy below)", fontsize=10)
    return _save(fig, path, fmt)
