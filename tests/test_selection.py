"""The joint-selection report, and select-joints on configs it cannot help."""

from __future__ import annotations

import dataclasses
import subprocess
import sys

from codegen.config import load_config
from codegen.selection import Candidate, Worst, report
from conftest import PAPER, ROOT


LIMITS = {"det_J_sigma_min": 0.0, "det_D_min": 0.0, "phi_max": 0.0, "J_sigma_ratio_min": 1e-3, "D_ratio_min": 1e-6}


def _candidate(sigma, j, d):
    """A candidate whose J_sigma and D guards see the ratios j and d (and the same singular values)."""
    worst = {"J_sigma_ratio_min": Worst(j, "plant", 1.0), "det_J_sigma_min": Worst(j, "plant", 1.0),
             "D_ratio_min": Worst(d, "model", 2.0), "det_D_min": Worst(d, "model", 2.0)}
    return Candidate(sigma=sigma, j_min={"plant": j, "model": j}, d_min={"plant": d, "model": d},
                     worst=worst, limits=LIMITS)


def test_auto_with_no_sound_candidate_says_loading_fails(config):
    auto = dataclasses.replace(config, sigma_auto=True)
    text, best = report(auto, [_candidate((1,), 1e-5, 0.2), _candidate((0,), 0.3, 1e-7)])
    assert best is None
    assert "no candidate keeps Assumptions 2 and 3" in text and "so loading it fails" in text
    assert "J_sigma near singular (Assumption 2)" in text and "D near singular (Assumption 3)" in text


def test_a_hand_set_sigma_that_is_not_the_best_is_reported():
    cfg = load_config(PAPER)
    text, best = report(cfg, [_candidate((0,), 0.5, 0.5), _candidate((1,), 0.4, 0.4)])
    assert best == (0,) and "differs from the config's sigma = [2]" in text


def test_unreachable_auto_motion_is_one_line_naming_the_file(tmp_path):
    bad = tmp_path / "bad_auto.toml"
    bad.write_text((ROOT / "configs" / "three_link_wall_normal_auto.toml").read_text()
                   .replace("offset = -0.6, amplitude = 0.1", "offset = -0.6, amplitude = 3.0"))
    proc = subprocess.run([sys.executable, "-m", "runtime", "select-joints", str(bad)],
                          capture_output=True, text=True, cwd=ROOT)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: bad_auto.toml: the desired motion leaves")


def test_select_joints_passes_a_sound_sigma_that_ranks_second_and_says_so(monkeypatch, capsys):
    """The paper arm's sigma = [2], scored below [1] but sound: exit 0, with its rank; the verdict is
    on the sigma the config runs, not on whether it tops a static score."""
    import runtime.cli as cli
    from codegen import selection
    monkeypatch.setattr(selection, "evaluate", lambda config: [_candidate((0,), 0.5, 0.5), _candidate((1,), 0.4, 0.4)])
    assert cli.main(["select-joints", str(PAPER)]) == 0
    out = capsys.readouterr().out
    assert out.strip().splitlines()[-1].startswith("verdict: PASS") and "it ranks 2 of the sound candidates" in out


def test_select_joints_fails_the_config_sigma_where_it_breaks_an_assumption(monkeypatch, capsys):
    import runtime.cli as cli
    from codegen import selection
    monkeypatch.setattr(selection, "evaluate", lambda config: [_candidate((0,), 0.5, 0.5), _candidate((1,), 1e-5, 0.4)])
    assert cli.main(["select-joints", str(PAPER)]) == 3
    last = capsys.readouterr().out.strip().splitlines()[-1]
    assert last.startswith("verdict: FAIL") and "J_sigma near singular (Assumption 2)" in last


def test_auto_is_sound_when_any_candidate_is(config):
    from codegen.selection import sound
    auto = dataclasses.replace(config, sigma_auto=True)
    assert sound(auto, [_candidate((1,), 1e-5, 0.2), _candidate((0,), 0.3, 0.2)])
    assert not sound(auto, [_candidate((1,), 1e-5, 0.2), _candidate((0,), 0.3, 1e-7)])
