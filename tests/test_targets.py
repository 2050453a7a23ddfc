"""The thesis targets are found from a clean clone, and the bundled copy matches the project's."""

import json
from pathlib import Path

from ddg_shell.references import targets


def test_targets_load_and_have_every_chapter():
    data = targets.thesis_targets()
    for key in ("ch2_cantilever_tip_force", "ch3_photoactive", "ch4_tape_spring", "ch6_neb"):
        assert key in data


def test_bundled_copy_matches_the_shared_reference():
    shared = Path(__file__).resolve().parents[2] / "shared" / "reference" / "thesis_targets.json"
    bundled = json.loads(targets._BUNDLED.read_text())
    if shared.exists():
        assert json.loads(shared.read_text()) == bundled
    assert bundled["ch2_pinched_cylinder"]["setup"]["w_ref"] == 1.82488e-5
