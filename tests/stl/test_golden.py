"""Monitor behaviour pinned by golden files (regenerate: python -m tests.stl.golden.regenerate)."""

import json

import pytest

from tests.stl.golden.regenerate import FORMULAS, HERE, run


@pytest.mark.parametrize("name", sorted(FORMULAS))
def test_monitor_traces_match_golden_files(name):
    golden = json.loads((HERE / f"monitor_{name}.json").read_text())
    assert golden["formula"] == FORMULAS[name]
    assert run(FORMULAS[name]) == golden
