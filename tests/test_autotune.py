"""`tune`: the search space, where each value lands, the cost, tuned.toml, and resuming."""

from __future__ import annotations

import csv
import dataclasses
import math
import re
import shutil
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from codegen.config import load_config
from conftest import HARDWARE, PAPER, ROOT, interrupt_after_rows, stored_rows
from runtime.analyses import autotune, draws
from runtime.analyses.autotune import INFEASIBLE, SCALE, Dimension, apply, draw_cost, space, tuned_toml
from runtime.resolve import resolve

@pytest.fixture(scope="module")
def short(tmp_path_factory):
    """paper_fig4_hardware cut to 4 s (metrics from 3 s): a search of a few candidates in seconds."""
    path = tmp_path_factory.mktemp("short") / "hw4.toml"
    path.write_text(HARDWARE.read_text().replace("t_end = 10.0", "t_end = 4.0"))
    return path


def test_dimension_is_log_uniform_between_its_bounds():
    d = Dimension("K1[0]", 0.5, 500.0, 8.0)
    assert d.to_unit(0.5) == 0.0 and d.to_unit(500.0) == pytest.approx(SCALE, rel=1e-15)
    assert d.to_unit(math.sqrt(0.5 * 500.0)) == pytest.approx(SCALE / 2, rel=1e-14)  # the geometric mean
    for x in (0.5, 3.0, 8.0, 123.4, 500.0):
        assert d.from_unit(d.to_unit(x)) == pytest.approx(x, rel=1e-14)
    assert d.from_unit(-3.0) == 0.5 and d.from_unit(SCALE + 1) == 500.0  # outside the box: its edge


def test_space_is_the_laws_gains_started_at_the_configs_values(config, hardware):
    keys = [d.key for d in space(hardware)]
    assert keys == ["K1[0]", "K2[0]", "K3[0]", "K4[0]", "K5[0]", "KI[0]", "eps[0]", "eps[1]", "eps[2]",
                    "rho1", "rho2", "rho3", "settling_time", "pole_ratio", "bandwidth"]
    start = {d.key: d.start for d in space(hardware)}
    assert start == {"K1[0]": 8.0, "K2[0]": 16.0, "K3[0]": 10.0, "K4[0]": 10.0, "K5[0]": 50.0, "KI[0]": 5.0,
                     "eps[0]": 2.0, "eps[1]": 2.0, "eps[2]": 2.0, "rho1": 10.0, "rho2": 5.0, "rho3": 20.0,
                     "settling_time": 2.0, "pole_ratio": 5.0, "bandwidth": 300.0}
    # paper_fig4: no estimator, no integral (KI starts at KI_START), and KI left out on request.
    paper = {d.key: d.start for d in space(config)}
    assert "bandwidth" not in paper and paper["KI[0]"] == autotune.KI_START
    assert "KI[0]" not in {d.key for d in space(config, integral=False)}
    for d in space(hardware):
        assert d.lower < d.start < d.upper
        assert (d.lower, d.upper) == autotune.BOUNDS[d.key.split("[")[0]]


def test_the_box_widens_to_a_start_outside_it_and_the_start_is_the_config_itself():
    """The UR5's K4 = 3000 and K5 = 5e-3 lie outside the paper-scale bounds: candidate 0 must
    still be the config's own gains, not their clipping to the box."""
    arm = load_config(ROOT / "configs" / "ur5_table_hardware.toml")
    dims = {d.key: d for d in space(arm)}
    assert dims["K4[0]"].upper == 30000.0 and dims["K5[0]"].lower == 5e-4 and dims["K4[0]"].lower == 0.5
    start = {k: d.from_unit(d.to_unit(d.start)) for k, d in dims.items()}
    for k, d in dims.items():
        assert start[k] == pytest.approx(d.start, rel=1e-12), k
    assert apply(arm, start).control.K4 == pytest.approx(arm.control.K4, rel=1e-12)


def test_a_hand_set_force_pid_is_searched_by_magnitude_with_its_sign_kept(tmp_path):
    """The UR5 task's PID (kp = 0, ki = -1110, kd = -0.1, by hand): its nonzero gains are searched
    within a decade, the zero one is left at zero, and a tuned value keeps the config's sign, in
    the law's PID and in tuned.toml."""
    arm = load_config(ROOT / "configs" / "ur5_table.toml")
    dims = {d.key: d for d in space(arm)}
    assert "kp[0]" not in dims and "settling_time" not in dims
    assert (dims["ki[0]"].lower, dims["ki[0]"].start, dims["ki[0]"].upper) == pytest.approx((111.0, 1110.0, 11100.0))
    assert (dims["kd[0]"].lower, dims["kd[0]"].start, dims["kd[0]"].upper) == pytest.approx((0.01, 0.1, 1.0))
    values = {**{k: d.start for k, d in dims.items()}, "ki[0]": 2000.0, "kd[0]": 0.3}
    tuned = apply(arm, values).force
    assert (tuned.kp, tuned.ki, tuned.kd, tuned.tf) == ((0.0,), (-2000.0,), (-0.3,), arm.force.tf)
    (tmp_path / "tuned.toml").write_text(tuned_toml(arm, values, "", tmp_path))
    back = load_config(tmp_path / "tuned.toml")
    assert back.force == tuned
    assert "tuned; was -1110.0" in (tmp_path / "tuned.toml").read_text()


def test_each_value_lands_where_the_law_reads_it(lib, hardware):
    values = {"K1[0]": 3.0, "K2[0]": 4.0, "K3[0]": 5.0, "K4[0]": 6.0, "K5[0]": 7.0, "KI[0]": 0.5,
              "eps[0]": 0.1, "eps[1]": 0.2, "eps[2]": 0.3, "rho1": 11.0, "rho2": 12.0, "rho3": 13.0,
              "settling_time": 1.5, "pole_ratio": 3.0, "bandwidth": 250.0}
    q0 = np.array([0.4, 1.8])
    before = resolve(hardware, lib, q0)
    got = resolve(apply(hardware, values), lib, q0)
    lay = lib.manifest.layouts["control"]

    def block(p, name):
        return p[lay[name].offset:lay[name].stop]

    for name in ("K1", "K2", "K3", "K4", "K5", "KI"):
        np.testing.assert_array_equal(block(got.p_ctrl, name), [values[f"{name}[0]"]], err_msg=name)
    np.testing.assert_array_equal(block(got.p_ctrl, "eps"), [0.1, 0.2, 0.3])
    rho = block(got.p_ctrl, "rho").reshape(lay["rho"].shape, order="F")
    np.testing.assert_array_equal(rho[:, 0], [11.0, 12.0, 13.0])
    np.testing.assert_array_equal(rho[:, 1:], hardware.control.rho[:, 1:])
    assert block(got.p_ctrl, "estimator")[1] == 250.0
    # The force PID is re-tuned for the new settling time and pole ratio (and K5, which its loop gain holds).
    assert got.pid[0].kp != before.pid[0].kp
    assert got.pid == resolve(dataclasses.replace(
        hardware, force=dataclasses.replace(hardware.force, settling_time=1.5, pole_ratio=3.0),
        control=dataclasses.replace(hardware.control, K5=(7.0,))), lib, q0).pid


def test_tuned_toml_is_the_config_with_the_values_and_its_comments(hardware, tmp_path):
    values = {d.key: d.start * 1.37 for d in space(hardware)}
    text = tuned_toml(hardware, values, "# header\n", tmp_path)
    path = tmp_path / "tuned.toml"
    path.write_text(text)
    back = load_config(path)
    want = apply(hardware, values)
    for f in dataclasses.fields(want.control):
        np.testing.assert_array_equal(getattr(back.control, f.name), getattr(want.control, f.name), err_msg=f.name)
    assert back.force == want.force and back.estimator == want.estimator
    assert back.plant == hardware.plant and back.sensors == hardware.sensors and back.targets == hardware.targets
    assert text.startswith("# header\n") and "# (hw) 20x paper_fig4" in text and "tuned; was 2.0" in text


def test_a_designed_config_tunes_into_one_that_gives_every_gain(tmp_path):
    """gains = "design": the search starts at the design, and tuned.toml drops the key and gives
    what was searched and what was not (the integral left out, kp = 0, tf) by number."""
    from runtime.design import load_designed

    designed = load_designed(ROOT / "configs" / "urdf_table.toml")
    dims = space(designed, integral=False)
    assert {d.key: d.start for d in dims}["ki[0]"] == pytest.approx(abs(designed.force.ki[0]))
    values = {d.key: d.start * 1.2 for d in dims}
    text = tuned_toml(designed, values, "", tmp_path)
    (tmp_path / "tuned.toml").write_text(text)
    back = load_config(tmp_path / "tuned.toml")
    want = apply(designed, values)
    assert not back.gains_design and '\ngains = "design"' not in text
    for name in ("K1", "K2", "K3", "K4", "K5", "KI"):
        np.testing.assert_allclose(getattr(back.control, name), getattr(want.control, name), rtol=1e-15,
                                   err_msg=name)
    assert back.control.KI == designed.control.KI and back.control.feedforward
    assert back.force.kp == (0.0,) and back.force.ki == want.force.ki and back.force.tf == designed.force.tf
    assert "KI = [5.0, 5.0, 5.0, 5.0, 5.0] # designed" in text


def test_a_tuned_urdf_config_still_finds_its_urdf_from_where_it_is_written(tmp_path):
    """[plant] urdf is relative to the config: tuned.toml, written elsewhere, points at the same file."""
    arm = load_config(ROOT / "configs" / "ur5_table.toml")
    where = tmp_path / "out" / "deeper"
    where.mkdir(parents=True)
    values = {d.key: d.start for d in space(arm)}
    (where / "tuned.toml").write_text(tuned_toml(arm, values, "", where))
    back = load_config(where / "tuned.toml")
    assert back.arm == arm.arm and back.plant == arm.plant


def test_an_absolute_urdf_path_is_kept_as_the_user_wrote_it(tmp_path):
    config_text = (ROOT / "configs" / "ur5_table.toml").read_text()
    absolute = (ROOT / "configs" / "urdf" / "ur5.urdf").resolve()
    path = tmp_path / "mine.toml"
    path.write_text(config_text.replace('urdf = "urdf/ur5.urdf"', f'urdf = "{absolute}"'))
    arm = load_config(path)
    where = tmp_path / "out"
    where.mkdir()
    text = tuned_toml(arm, {d.key: d.start for d in space(arm)}, "", where)
    assert f'urdf = "{absolute}"' in text


def test_a_failed_verify_is_named_by_its_cause_not_as_a_nan_error():
    from runtime.cli import _worst_and_failed

    v = {"draws": 3, "worst_position_error_max": math.nan, "worst_force_error_rms_relative": math.nan,
         "failed": {"ContactLost": 2, "NonFiniteState": 1}}
    line = _worst_and_failed(v)
    assert "nan" not in line and "ContactLost on 2, NonFiniteState on 1 of 3 draws" in line
    v.update(worst_position_error_max=2e-3, worst_force_error_rms_relative=0.02, failed={"ContactLost": 1})
    assert _worst_and_failed(v) == ("worst position error 0.002 rad, worst force RMS 2.00%; "
                                    "stopped early: ContactLost on 1 of 3 draws")


def _row(status="ok", t_stop=10.0, pos=1e-3, force=0.01, lam=2.0):
    return {"status": status, "t_stop": t_stop, "position_error_max_q1": pos, "position_error_max": pos,
            "force_error_rms_relative_1": force, "force_error_rms_relative": force,
            "constraint_residual_max": 1e-15, "tau_max_whole_run": 20.0, "lambda_min_1": lam, "lambda_min": lam}


def test_draw_cost_is_the_worse_error_over_its_target_or_infeasible(hardware):
    # Targets of paper_fig4_hardware: 5e-3 rad, 5 %, |tau| <= 30 (the rows' peak is 20 N m), lambda > 0.
    assert draw_cost(_row(pos=1e-3, force=0.01), hardware) == pytest.approx(0.2)
    assert draw_cost(_row(pos=1e-3, force=0.04), hardware) == pytest.approx(0.8)
    # A peak of 27 N m is 0.9 of the limit: 5 x (0.9 - 0.8) = 0.5 on top.
    assert draw_cost({**_row(pos=1e-3, force=0.01), "tau_max_whole_run": 27.0}, hardware) == pytest.approx(0.7)
    no_tau = dataclasses.replace(hardware, targets=dataclasses.replace(hardware.targets, tau_max=math.inf))
    assert draw_cost({**_row(pos=1e-3, force=0.01), "tau_max_whole_run": 27.0}, no_tau) == pytest.approx(0.2)
    assert draw_cost(_row(pos=0.5, force=0.04), hardware) == INFEASIBLE  # capped: feasible stays below infeasible
    assert draw_cost(_row(status="ContactLost", t_stop=2.5, pos=math.nan), hardware) == pytest.approx(17.5)
    assert draw_cost(_row(status="crashed", t_stop=math.nan), hardware) == 20.0
    assert draw_cost(_row(lam=0.0), hardware) == 10.0  # lambda <= 0: infeasible though it ran to the end
    no_target = dataclasses.replace(hardware, targets=dataclasses.replace(hardware.targets, lambda_min=-math.inf))
    assert draw_cost(_row(lam=-1.0), no_target) == 10.0  # even when no target names lambda
    assert draw_cost({**_row(), "tau_max_whole_run": 31.0}, hardware) == 10.0
    assert autotune.worst_case([_row(force=0.01), _row(force=0.045)], hardware) == pytest.approx(0.9)


def _history(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


@pytest.fixture(scope="module")
def searched(short, tmp_path_factory):
    out = tmp_path_factory.mktemp("search")
    lines: list[str] = []
    started = time.perf_counter()
    result = autotune.tune(short, draws=2, budget=14, out=out, workers=2, verify=3, progress=False,
                           report=lines.append)
    result.summary["measured_here_s"] = time.perf_counter() - started
    (out / "report.txt").write_text("\n".join(lines))
    return out, result


def test_a_search_reports_each_generation_and_the_time_of_the_whole_command(searched):
    """A line per generation (without a terminal there is no progress bar), then one per stage
    after the search; the summary's time is the whole call's, search, re-rank and verify."""
    out, result = searched
    lines = (out / "report.txt").read_text().splitlines()
    generations = [ln for ln in lines if ln.startswith("generation ")]
    assert generations and re.fullmatch(r"generation 0: \d+/14 candidates, best cost [0-9.e+-]+ \(candidate \d+, "
                                        r"\d of 2 draws passed(, [A-Za-z,]+)?\), \d+ s", generations[0]), generations
    assert [int(ln.split("/")[0].split()[-1]) for ln in generations] == sorted(
        int(ln.split("/")[0].split()[-1]) for ln in generations)
    assert any(ln.startswith("searched 14 candidates") for ln in lines)
    assert lines[-1].startswith("verifying candidate")
    s = result.summary
    assert s["search_time_s"] < s["wall_time_s"] <= s["measured_here_s"]


def test_a_search_starts_at_the_config_and_keeps_its_best(searched, short):
    out, result = searched
    rows = _history(out / "history.csv")
    assert len(rows) == 14 and sorted(int(r["candidate"]) for r in rows) == list(range(14))
    config = load_config(short)
    start = next(r for r in rows if r["candidate"] == "0")
    assert all(float(start[d.key]) == pytest.approx(d.start, rel=1e-12) for d in space(config))
    # Candidate 0's cost, recomputed here: the config itself on the same two draws, to t_end.
    factors = draws.draw_factors(2, len(config.robot.uncertain), 0.10, "random-sign", 0)
    from runtime.library import Library
    lib = Library(config.structure)
    again = [draws.draw_row(config, lib, k, factors[k]) for k in range(2)]
    # The start went through log-space (1 ulp on each gain), which the loop amplifies to 6e-11.
    assert float(start["cost"]) == pytest.approx(autotune.worst_case(again, config), rel=1e-9)
    # The early cut: candidates at the cap on the probe run (infeasible, or ten times a target off,
    # which a run may be with no fatal stop) are not run on every draw.
    cut = [r for r in rows if r["stage"] == "cut"]
    assert cut and all(float(r["cost"]) >= INFEASIBLE for r in cut)
    assert all(r["status"] != "ok" for r in cut if float(r["cost"]) > INFEASIBLE)
    assert any(float(r["cost"]) < INFEASIBLE for r in rows if r["stage"] == "full")
    # The finalists: the best fully run candidates, run again on the tuning draws and four times more.
    # Their worst case over that superset of draws is no better than over the tuning draws.
    rerank = result.summary["rerank"]
    full = sorted((r for r in rows if r["stage"] == "full"), key=lambda r: float(r["cost"]))
    finalists = rerank["finalists"]
    assert rerank["draws"] == 10 and [f["candidate"] for f in sorted(finalists, key=lambda f: f["tuning_cost"])] \
        == [int(r["candidate"]) for r in full[:autotune.RERANK_TOP]]
    assert all(f["cost"] >= f["tuning_cost"] * (1 - 1e-12) for f in finalists)
    assert finalists == sorted(finalists, key=lambda f: f["cost"]) and result.cost == finalists[0]["cost"]
    chosen = next(r for r in rows if int(r["candidate"]) == finalists[0]["candidate"])
    assert result.values == {d.key: float(chosen[d.key]) for d in space(config)}
    for name in ("tuned.toml", "summary.json", "convergence.png", "tune.json", "state.pkl"):
        assert (out / name).stat().st_size > 0, name
    assert result.summary["verify"]["draws"] == 3 and 0 <= result.summary["verify"]["pass_rate"] <= 1


def test_tuned_toml_runs_in_simulate_as_the_best_candidate_did(searched):
    out, result = searched
    proc = subprocess.run([sys.executable, "-m", "runtime", "simulate", str(out / "tuned.toml"), "--out",
                           str(out / "sim"), "--no-figure"], capture_output=True, text=True, cwd=ROOT)
    assert proc.returncode in (0, 3), proc.stderr  # it runs to the end; PASS or a missed target
    assert "verdict:" in proc.stdout


def test_resume_continues_with_the_same_candidates(searched, short, tmp_path):
    """Stopped at 6 of 14 (inside the first generation) and resumed: the history equals the straight run's."""
    out, _ = searched
    straight = _history(out / "history.csv")
    autotune.tune(short, draws=2, budget=6, out=tmp_path, workers=2, verify=0, progress=False)
    assert len(_history(tmp_path / "history.csv")) == 6
    with pytest.raises(autotune.InputError, match="pass --resume"):
        autotune.tune(short, draws=2, budget=14, out=tmp_path, workers=2, verify=0, progress=False)
    with pytest.raises(autotune.InputError, match="holds another search: seed was 0, is 5"):
        autotune.tune(short, draws=2, budget=14, out=tmp_path, seed=5, workers=2, verify=0, progress=False,
                      resume=True)
    # The search is of the config's content: an edited copy is another search, a copy elsewhere with a
    # comment of its own is the same one.
    edited, commented = tmp_path / "edited" / "hw4.toml", tmp_path / "commented" / "hw4.toml"
    for path, text in ((edited, short.read_text().replace("t_end = 4.0", "t_end = 5.0")),
                       (commented, "# my copy\n" + short.read_text())):
        path.parent.mkdir()
        path.write_text(text)
    with pytest.raises(autotune.InputError, match="holds another search: config.simulation.t_end was 4.0, is 5.0"):
        autotune.tune(edited, draws=2, budget=14, out=tmp_path, workers=2, verify=0, progress=False, resume=True)
    np.random.seed(12345)  # as in a new process (cma keeps its own generator, pickled with it)
    autotune.tune(commented, draws=2, budget=14, out=tmp_path, workers=2, verify=0, progress=False, resume=True)
    resumed = _history(tmp_path / "history.csv")
    key = lambda r: int(r["candidate"])  # noqa: E731
    strip = lambda rs: [{k: v for k, v in r.items() if k != "wall_s"} for r in sorted(rs, key=key)]  # noqa: E731
    assert strip(resumed) == strip(straight)


@pytest.mark.parametrize("args, message", [
    (["--budget", "1"], "--budget must be an integer >= 2, got 1"),
    (["--frontier", "speed=1,2"], "--frontier must be KEY=V1,V2,... with KEY one of ['tau_max', 'encoder_bits']"),
    (["--frontier", "encoder_bits=12.5"], "--frontier encoder_bits: the values must be integers in 4..32"),
    (["--frontier", "tau_max=-3"], "--frontier tau_max: the values must be numbers > 0 (N m)"),
])
def test_bad_tune_options_get_one_line(tmp_path, args, message):
    proc = subprocess.run([sys.executable, "-m", "runtime", "tune", str(PAPER), "--draws", "2", "--budget", "4",
                           "--out", str(tmp_path), *args], capture_output=True, text=True, cwd=ROOT)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"error: {message}"), proc.stderr


def test_frontier_config_changes_only_its_setting(hardware, tmp_path):
    for key, value, check in (
            ("tau_max", 12.0, lambda c: c.actuators.tau_max == (12.0, 12.0) and c.control.tau_max == (12.0, 12.0)
             and c.targets.tau_max == 12.0),
            ("encoder_bits", 14, lambda c: c.sensors.q.quantum == c.sensors.theta.quantum == 2 * math.pi / 2**14
             and c.sensors.q.delay == 1)):
        path = tmp_path / f"{key}.toml"
        path.write_text(autotune.variant_toml(hardware, key, value))
        c = load_config(path)
        assert check(c), key
        assert c.control.K1 == hardware.control.K1 and c.plant == hardware.plant


def test_ctrl_c_during_a_search_keeps_whole_candidates_and_resumes(short, tmp_path):
    out = tmp_path / "t"
    args = ["tune", str(short), "--draws", "2", "--budget", "30", "--workers", "1", "--verify", "0", "--out", str(out)]
    history = out / "history.csv"
    proc = interrupt_after_rows(args, out / autotune.HISTORY, 3)
    err = proc.stderr
    assert proc.returncode == 130 and "Traceback" not in err
    saved = len(_history(history))  # the export, written on the interrupt, holds every committed candidate
    assert 3 <= saved < 30 and saved == stored_rows(out / autotune.HISTORY)
    assert err.strip() == (f"interrupted: {saved} of 30 candidates are saved in {out}; continue with the same "
                           "command and --resume")
    done = subprocess.run([sys.executable, "-m", "runtime", *args, "--resume"], cwd=ROOT, capture_output=True, text=True)
    assert done.returncode in (0, 3), done.stderr
    rows = _history(history)
    assert sorted(int(r["candidate"]) for r in rows) == list(range(30))


def test_a_search_killed_outright_resumes_to_the_uninterrupted_history(searched, short, tmp_path):
    """kill -9 (no handler runs, no export is written) after three committed candidates: the
    store holds them whole, and the resumed search's history is the straight run's."""
    out = tmp_path / "t"
    args = ["tune", str(short), "--draws", "2", "--budget", "14", "--workers", "2", "--verify", "0", "--out", str(out)]
    proc = interrupt_after_rows(args, out / autotune.HISTORY, 3, sig=signal.SIGKILL)
    assert proc.returncode == -signal.SIGKILL and 3 <= stored_rows(out / autotune.HISTORY) < 14
    assert not (out / "history.csv").exists()
    done = subprocess.run([sys.executable, "-m", "runtime", *args, "--resume"], cwd=ROOT, capture_output=True,
                          text=True, timeout=600)
    assert done.returncode in (0, 3), done.stderr
    strip = lambda rs: sorted(({k: v for k, v in r.items() if k != "wall_s"} for r in rs),  # noqa: E731
                              key=lambda r: int(r["candidate"]))
    assert strip(_history(out / "history.csv")) == strip(_history(searched[0] / "history.csv"))


def test_a_search_without_its_checkpoint_is_refused_in_one_line(searched, short, tmp_path):
    out = tmp_path / "t"
    shutil.copytree(searched[0], out)
    (out / "state.pkl").unlink()
    with pytest.raises(autotune.InputError, match=r"holds candidates but not the optimiser's checkpoint state.pkl"):
        autotune.tune(short, draws=2, budget=14, out=out, workers=1, verify=0, progress=False, resume=True)
    (out / autotune.HISTORY).unlink()
    with pytest.raises(autotune.InputError, match=r"holds a history.csv without its history.sqlite"):
        autotune.tune(short, draws=2, budget=14, out=out, workers=1, verify=0, progress=False, resume=True)


def test_a_search_on_an_explicit_model_draws_plants_from_its_box_and_keeps_its_model_file(short, tmp_path):
    """The model file moves with tuned.toml; every draw (search and verify) is a plant of the box."""
    from runtime.modelfile import model_document
    config = load_config(short)
    src = tmp_path / "task"
    src.mkdir()
    (src / "identified.toml").write_text(model_document(config, config.plant, {"k1": (9.0, 11.0)}))
    text = short.read_text().replace("[model]\nmismatch = 0.10\nseed = 1\n", "")
    (src / "hw4.toml").write_text('model = "identified.toml"\n' + text)
    out = tmp_path / "out"
    result = autotune.tune(src / "hw4.toml", draws=1, budget=2, out=out, workers=1, verify=1, progress=False)
    assert result.summary["verify"]["draws"] == 1
    tuned = load_config(out / "tuned.toml")
    assert tuned.model == config.plant and tuned.box.boxed(tuned.robot.param_names) == ("k1",)
    verify = (out / "verify" / "draws.csv").read_text().splitlines()
    assert verify[0].split(",")[-2:] == ["d_k1", "detail"] and len(verify) == 2
    assert '"box": 1.0' in (out / "tune.json").read_text()
