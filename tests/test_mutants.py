"""The mutation gate's list stays valid, and the gate judges a kill by a test that passes unmutated.

`make mutants` reports a missing snippet as a list error only after minutes of
setup; this finds a refactor that moved one in a second.
"""

from __future__ import annotations

import subprocess
from pathlib import Path

import pytest

import mutants
from mutants import MUTANTS, ROOT


@pytest.mark.parametrize("mutant", MUTANTS, ids=lambda m: m.name)
def test_the_snippet_occurs_exactly_once_and_its_tests_exist(mutant):
    assert (ROOT / mutant.path).read_text().count(mutant.old) == 1
    for test in mutant.tests:
        assert (ROOT / test.split("::")[0]).is_file()


def _pytest_run(stdout: str, returncode: int) -> subprocess.CompletedProcess:
    return subprocess.CompletedProcess(args=[], returncode=returncode, stdout=stdout, stderr="")


def test_a_kill_counts_only_when_its_catching_test_passes_unmutated(monkeypatch, capsys):
    # Two clones; the unmutated run of one node fails (a flaky or broken test), the other's passes.
    def fake_tests(scratch, tests, first_failure=True):
        assert not first_failure  # every catching test is judged, not only the first to fail
        failed = [t for t in tests if t.endswith("test_b")]
        return _pytest_run("".join(f"FAILED {t} - AssertionError: x\n" for t in failed), 1 if failed else 0)

    monkeypatch.setattr(mutants, "_tests", fake_tests)
    catchers = {"m1": ("tests/test_x.py::test_a",), "m2": ("tests/test_x.py::test_b",),
                "m3": ("tests/test_x.py::test_a",)}
    assert mutants._unmutated_failures([Path("c0"), Path("c1")], catchers) == ["m2"]
    assert "m2: the tests that caught it fail without it too" in capsys.readouterr().out


def test_a_node_is_not_judged_by_another_whose_name_it_begins(monkeypatch):
    # test_a passes; test_ab fails: the summary's FAILED test_ab says nothing of test_a.
    monkeypatch.setattr(mutants, "_tests", lambda scratch, tests, first_failure=True:
                        _pytest_run("FAILED tests/test_x.py::test_ab - boom\n", 1))
    assert mutants._unmutated_failures([Path("c0")], {"m": ("tests/test_x.py::test_a",),
                                                       "n": ("tests/test_x.py::test_ab",)}) == ["n"]


def test_a_run_that_crashes_without_a_summary_vouches_for_none_of_its_tests(monkeypatch):
    monkeypatch.setattr(mutants, "_tests", lambda scratch, tests, first_failure=True: _pytest_run("", -11))
    assert mutants._unmutated_failures([Path("c0")], {"m": ("tests/test_x.py",)}) == ["m"]


def test_the_failing_nodes_are_read_from_the_summary_with_their_parameters():
    out = ("....F\nFAILED tests/test_u.py::test_pose[ur5_payload] - AssertionError: not close\n"
           "ERROR tests/test_v.py - ImportError: no module\n2 failed\n")
    assert mutants._failures(_pytest_run(out, 1)) == ["tests/test_u.py::test_pose[ur5_payload]", "tests/test_v.py"]
