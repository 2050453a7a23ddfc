"""Acceptance checks: informative checks show their verdict but do not gate; the basis is validated and indexed."""

from pathlib import Path

import pytest

from ddg_shell.post.index import summary_line, write_index
from ddg_shell.post.report import Check, SuiteResult


def test_an_informative_failure_does_not_fail_the_suite_and_is_labelled(tmp_path):
    checks = [Check("fit", "within 10 %", "-11.6 %", False, basis="calibrated-then-predicted", gated=False),
              Check("ritz", "within 6 %", "+3.6 %", True, basis="second method")]
    result = SuiteResult("chX", checks, 1.0, tmp_path / "chX" / "report.md")
    assert result.passed and checks[0].verdict == "FAIL (informative)" and not checks[0].failed
    assert summary_line([result]) == "1 pass, 0 fail, 0 not run, 1 informative failure (not gated)"
    text = write_index(tmp_path, [result], {"chX": "quick"})
    assert "| calibrated-then-predicted |" in text and "| second method |" in text


def test_a_gated_failure_fails_the_suite_and_round_trips_through_json(tmp_path):
    checks = [Check("bound", "< 1 %", "2 %", False, basis="closed form"), Check("later", "x", "no mesh", None)]
    result = SuiteResult("chY", checks, 2.0, Path("report.md"))
    assert not result.passed and checks[0].failed and not checks[1].failed
    result.save(tmp_path / "result.json", "quick")
    loaded, level = SuiteResult.load(tmp_path / "result.json")
    assert level == "quick" and not loaded.passed and loaded.checks[0].basis == "closed form"


def test_an_unknown_basis_is_refused():
    with pytest.raises(ValueError, match="basis 'guess'"):
        Check("c", "x", "y", True, basis="guess")


def test_every_check_of_every_validation_suite_names_its_basis():
    """Static: each ``Check(...)`` call in ``ddg_shell.validation`` passes ``basis=`` (the index's basis column)."""
    import ast

    import ddg_shell.validation as validation

    missing = []
    for path in sorted(Path(validation.__file__).parent.glob("*.py")):
        tree = ast.parse(path.read_bytes())
        for node in ast.walk(tree):
            if isinstance(node, ast.Call) and getattr(node.func, "id", None) == "Check" \
                    and not any(k.arg in ("basis", None) for k in node.keywords):
                missing.append(f"{path.name}:{node.lineno}")
    assert not missing, missing
