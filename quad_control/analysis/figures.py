"""Figures in the style of paper 000: position/heading histories (Figs. 3-5, 7) and normalised
rotor thrusts (Fig. 6). Inputs are plain arrays so that bags and in-process runs share them."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

_STYLES = ["--", "-", "-.", ":", (0, (5, 1)), (0, (3, 1, 1, 1))]
_COLORS = ["tab:red", "tab:green", "tab:blue", "tab:purple", "tab:orange", "tab:brown"]


@dataclass
class Series:
    """One run: time [s], position (n, 3) [m], yaw (n,) [rad], and their setpoints."""

    label: str
    t: np.ndarray
    position: np.ndarray
    yaw: np.ndarray
    position_sp: np.ndarray
    yaw_sp: np.ndarray
    thrust_cmd: np.ndarray | None = None  # (n, n_rotors) [N]
    thrust_max: np.ndarray | None = None


def plot_position_yaw(runs: list[Series], path: Path, title: str = "") -> Path:
    """x1, x2, x3 [m] and yaw [deg] against time, runs overlaid, setpoint dotted."""
    fig, axes = plt.subplots(4, 1, figsize=(7, 9), sharex=True)
    labels = ["$x_1$ [m]", "$x_2$ [m]", "$x_3$ [m]", r"$\psi$ [deg]"]
    for i, ax in enumerate(axes):
        r0 = runs[0]
        sp = np.degrees(r0.yaw_sp) if i == 3 else r0.position_sp[:, i]
        ax.plot(r0.t, sp, color="k", lw=0.8, ls=":", label="setpoint")
        for j, r in enumerate(runs):
            y = np.degrees(r.yaw) if i == 3 else r.position[:, i]
            ax.plot(r.t, y, ls=_STYLES[j % len(_STYLES)], color=_COLORS[j % len(_COLORS)],
                    lw=1.4, label=r.label)
        ax.set_ylabel(labels[i])
        ax.grid(alpha=0.3)
    axes[0].legend(loc="upper right", fontsize=8)
    axes[-1].set_xlabel("t [s]")
    if title:
        axes[0].set_title(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_thrusts(run: Series, path: Path, title: str = "") -> Path:
    """Rotor thrust commands normalised by T_max (paper 000 Fig. 6)."""
    assert run.thrust_cmd is not None and run.thrust_max is not None
    n = run.thrust_cmd.shape[1]
    fig, axes = plt.subplots(n, 1, figsize=(7, 1.8 * n), sharex=True)
    for i, ax in enumerate(np.atleast_1d(axes)):
        ax.plot(run.t, run.thrust_cmd[:, i] / run.thrust_max[i], lw=1.0)
        ax.axhline(1.0, color="k", lw=0.6, ls="--")
        ax.axhline(0.0, color="k", lw=0.6, ls="--")
        ax.set_ylim(-0.1, 1.1)
        ax.set_ylabel(f"$T_{i + 1}/T_M$")
        ax.grid(alpha=0.3)
    np.atleast_1d(axes)[0].set_title(title or f"normalised rotor thrusts ({run.label})")
    np.atleast_1d(axes)[-1].set_xlabel("t [s]")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_runs(out: Path, runs: list[tuple[str, object]], title: str = "") -> list[Path]:
    """The report figures of several labelled trajectories (objects with the fields of
    :class:`quad_control.analysis.trajectory.Trajectory`): ``position_yaw.png`` (overlaid) and
    ``thrusts_<label>.png`` each ('#' in a label becomes '_'). Returns the paths."""
    series = [Series(label, tr.t, tr.position, tr.yaw, tr.position_sp, tr.yaw_sp,
                     tr.thrust_cmd, tr.thrust_max) for label, tr in runs]
    paths = [plot_position_yaw(series, out / "position_yaw.png", title=title)]
    paths += [plot_thrusts(s, out / f"thrusts_{s.label.replace('#', '_')}.png") for s in series]
    return paths
