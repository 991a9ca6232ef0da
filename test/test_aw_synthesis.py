"""Theorem 1 on a small instance (two vertices at 10 % of the paper's), checked a posteriori."""

import numpy as np
import pytest

from quad_control.aw.augmented import build_augmented, simulate
from quad_control.aw.linearize import linearize
from quad_control.aw.synthesis import PAPER_VERTICES, SynthesisError, q_blocks, synthesize
from quad_control.config import CONFIG_DIR
from quad_control.loop.configuration import build_config
from quad_control.loop.scenario import load_scenario


@pytest.fixture(scope="module")
def small():
    cfg = build_config(load_scenario(CONFIG_DIR / "experiments" / "paper000_step.yaml"))
    aug = build_augmented(linearize(cfg))
    verts = PAPER_VERTICES[[0, 4]] * 0.1
    try:
        res = synthesize(aug, [1, 1, 1, 0], verts)
    except SynthesisError as exc:  # report, do not hide
        pytest.fail(f"small LMI instance failed: {exc}")
    return aug, verts, res


def test_small_instance_certificate(small):
    aug, verts, res = small
    assert res.gamma > 0
    assert res.check["Q_min_eig"] > 0
    assert res.check["lmi_max_eig"] < 1e-6  # solver accuracy (strict margin 1e-7)
    P = np.linalg.inv(res.Q)
    for r in verts:
        xi = aug.vertex_state(r)
        assert xi @ P @ xi <= 1.0 + 1e-6
    assert np.allclose(res.D_aw[res.n_c:], 0.0)


def test_small_instance_simulation(small):
    aug, verts, res = small
    P = np.linalg.inv(res.Q)
    for r in verts:
        xi, ze, _ = simulate(aug, aug.vertex_state(r), 3000, res.B_aw, res.D_bar)
        V = np.einsum("ki,ij,kj->k", xi, P, xi)
        assert V[-1] < 1e-2 * V[0]
        J = float(np.sum((ze * res.weights) ** 2))
        assert J <= res.gamma * (1 + 1e-3) + 1e-9


@pytest.mark.parametrize("structure, sizes", [
    ("block", [12, 20, 20, 12]),
    ("full", [64]),
    ("altitude/x2_roll+x1_pitch/yaw", [12, 40, 12]),
    ("yaw+altitude/x1_pitch/x2_roll", [24, 20, 20]),
])
def test_q_blocks_partition_the_state(structure, sizes, small):
    blocks = q_blocks(structure, small[0])
    assert [len(b) for b in blocks] == sizes
    assert sorted(i for b in blocks for i in b) == list(range(64))


@pytest.mark.parametrize("structure", ["altitude/yaw", "altitude/x2_roll/x1_pitch/yaw/yaw",
                                       "altitude/x2_roll+x1_pitch/heading", ""])
def test_q_blocks_refuse_a_bad_structure(structure, small):
    with pytest.raises(ValueError, match="structure"):
        q_blocks(structure, small[0])
