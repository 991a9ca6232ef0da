"""``quad montecarlo --study rate`` (a rate design against C_exp, paper 001): the plant
perturbation, the summary, the run log, both backends (tiny flights; the full study is the
command's own, see docs/paper001.md)."""

from __future__ import annotations

import numpy as np
import pytest

from quad_control.cli import main
from quad_control.config import load_airframe
from quad_control.tools.montecarlo import load_runs, study_header
from quad_control.tools.studies import DEFAULT_RANGES, RateStudy, perturbed_plant

summarize = RateStudy().summarize


def test_perturbed_plant_applies_every_draw():
    af = load_airframe("tiltquad")
    new, d = perturbed_plant(af, np.random.default_rng(1), DEFAULT_RANGES)
    fj = np.array(d["inertia_factor"])
    assert np.allclose(np.diag(new.inertia), np.diag(af.inertia) * fj)
    assert np.all(np.abs(fj - 1) <= 0.2) and abs(d["gyro_delay_factor"] - 1) <= 0.5
    for r0, r1, f in zip(af.rotors, new.rotors, d["rotor_tau_factor"], strict=True):
        assert r1.tau_up == pytest.approx(r0.tau_up * f) and abs(f - 1) <= 0.3
        if r0.tilt is not None:
            assert r1.tilt.mode_hz == pytest.approx(r0.tilt.mode_hz * d["mode_hz_factor"])
    assert new.mass == af.mass  # the mass is not perturbed
    # zero ranges: the nominal plant
    same, _ = perturbed_plant(af, np.random.default_rng(1), dict.fromkeys(DEFAULT_RANGES, 0.0))
    assert np.array_equal(same.inertia, af.inertia)


def _run(i, c, d, unstable=None):
    run = {"index": i, "draw": {}}
    for t in ("hover", "disturbance"):
        run[t] = {"c_exp": dict(zip(("roll", "pitch", "yaw"), c, strict=True)),
                  "design": dict(zip(("roll", "pitch", "yaw"), d, strict=True))}
    if unstable:
        run["disturbance"]["design"] = {"unstable": unstable}
    return run


def test_summary_counts_better_unstable_and_lists_why():
    runs = [_run(0, (1, 1, 1), (0.5, 0.5, 0.5)),
            _run(1, (1, 1, 1), (0.5, 0.995, 0.5)),  # within the 1 % margin: not better
            _run(2, (1, 1, 1), (0.5, 0.5, 0.5), unstable="attitude error 120 deg")]
    s = summarize(runs)
    assert s["stable_share"] == {"c_exp": 1.0, "design": pytest.approx(2 / 3)}
    assert s["unstable_runs"]["design"] == [2]
    assert s["share_design_better"]["hover.roll"] == 1.0
    assert s["share_design_better"]["hover.pitch"] == pytest.approx(2 / 3)
    assert s["share_design_better"]["disturbance.roll"] == pytest.approx(2 / 3)
    assert s["share_design_better_everywhere"] == pytest.approx(1 / 3)
    why = {nb["index"]: nb["why"] for nb in s["not_better"]}
    assert set(why) == {1, 2}
    assert any("hover.pitch" in w for w in why[1])
    assert why[2] == ["disturbance: design unstable (attitude error 120 deg)"]


def test_refusals(capsys, tmp_path):
    rate = ["montecarlo", "--study", "rate"]
    assert main([*rate, "--design", str(tmp_path / "none.yaml"), "--runs", "1",
                 "--out", str(tmp_path / "o")]) == 2
    assert "none.yaml" in capsys.readouterr().err
    assert main([*rate, "--design", "x.yaml", "--inertia", "1.5"]) == 2
    assert "--inertia" in capsys.readouterr().err
    assert main([*rate, "--out", str(tmp_path / "o")]) == 2  # no --design
    assert "--design: required" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


def _header(design, seed=0):
    import hashlib

    from quad_control.config import CONFIG_DIR

    ex = CONFIG_DIR / "experiments"
    return study_header("rate", {
        "design": str(design), "design_sha256": hashlib.sha256(design.read_bytes()).hexdigest(),
        "scenarios": [str(ex / "paper001_hover.yaml"), str(ex / "paper001_disturbance.yaml")],
        "ranges": dict(DEFAULT_RANGES), "hover_s": 10.0, "seed": seed, "lost_deg": 90.0})


def test_report_and_resume_read_the_run_log(tmp_path, capsys):
    """``--report`` summarises ``runs.jsonl`` without flying (a line cut by a stop is
    skipped); a log of other settings is refused by ``--report`` and ``--resume``."""
    import json

    from quad_control.config import CONFIG_DIR

    design = CONFIG_DIR / "rate" / "tiltquad_robust.yaml"
    out = tmp_path / "mc"
    out.mkdir()
    runs = [_run(0, (1, 1, 1), (0.5, 0.5, 0.5)), _run(3, (1, 1, 1), (0.5, 0.995, 0.5))]
    lines = [json.dumps({"header": _header(design)})] + [json.dumps(r) for r in runs]
    (out / "runs.jsonl").write_text("\n".join(lines) + "\n" + lines[1][:40])
    assert sorted(load_runs(out / "runs.jsonl", _header(design))) == [0, 3]
    rate = ["montecarlo", "--study", "rate", "--design", str(design)]
    assert main([*rate, "--out", str(out), "--report"]) == 0
    text = capsys.readouterr().out
    assert "not better: [3]" in text
    data = json.loads((out / "montecarlo.json").read_text())
    assert [r["index"] for r in data["runs"]] == [0, 3]
    assert data["summary"]["share_design_better"]["hover.pitch"] == pytest.approx(0.5)
    assert (out / "montecarlo_rate.png").stat().st_size > 5000
    for flag in ("--report", "--resume"):
        assert main([*rate, "--out", str(out), "--seed", "1", flag]) == 2
        assert "another study" in capsys.readouterr().err
    assert main([*rate, "--out", str(tmp_path / "none"), "--report"]) == 2
    assert "no finished run" in capsys.readouterr().err
    assert not (tmp_path / "none").exists()


def test_runs_fly_on_dask_and_processes_alike(tmp_path):
    """Two perturbed plants on tiny copies of the tests (0.5 s each): the dask backend (a
    LocalCluster of one worker) and the local one give the same runs, written to runs.jsonl."""
    import json

    import yaml

    from quad_control.config import CONFIG_DIR

    short = {}
    for t in ("hover", "disturbance"):
        data = yaml.safe_load((CONFIG_DIR / "experiments" / f"paper001_{t}.yaml").read_text())
        data["duration_s"] = 0.5
        data.pop("gusts", None)
        data["disturbances"] = [{"t_start_s": 0.1, "t_end_s": 0.3, "torque_nm": [0, 2.0, 0]}]
        data["variants"] = {"c_exp": data["variants"]["c_exp"]}
        short[t] = tmp_path / f"{t}.yaml"
        short[t].write_text(yaml.safe_dump(data))
    design = str(CONFIG_DIR / "rate" / "tiltquad_robust.yaml")
    outs = {}
    for backend in ("processes", "dask"):
        out = tmp_path / backend
        assert main(["montecarlo", "--study", "rate", "--design", design,
                     "--hover", str(short["hover"]),
                     "--disturbance", str(short["disturbance"]), "--hover-s", "0.5",
                     "--runs", "2", "--jobs", "1", "--backend", backend,
                     "--out", str(out)]) == 0
        lines = (out / "runs.jsonl").read_text().splitlines()
        outs[backend] = sorted((json.loads(x) for x in lines[1:]), key=lambda r: r["index"])
    assert [r["index"] for r in outs["dask"]] == [0, 1]
    assert outs["dask"] == outs["processes"]
    assert outs["dask"][0]["disturbance"]["design"]["pitch"] > 0.0
