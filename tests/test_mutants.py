"""The mutation gate's list stays valid: each snippet is still in the tree, once.

`make mutants` reports a missing snippet as a list error only after minutes of
setup; this finds a refactor that moved one in a second.
"""

from __future__ import annotations

import pytest

from mutants import MUTANTS, ROOT


@pytest.mark.parametrize("mutant", MUTANTS, ids=lambda m: m.name)
def test_the_snippet_occurs_exactly_once_and_its_tests_exist(mutant):
    assert (ROOT / mutant.path).read_text().count(mutant.old) == 1
    for test in mutant.tests:
        assert (ROOT / test.split("::")[0]).is_file()
