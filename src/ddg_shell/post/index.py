"""The summary index of a validation run: one row per acceptance check of every suite (``DIR/index.md``).

Each row shows the suite (linked to its report), the case, the reference
(the acceptance criterion), our measured value, the relative error where the
check carries numbers, the mesh, the case's run time and the verdict.
"""

from __future__ import annotations

import os
from pathlib import Path

from .report import Column, SuiteResult, markdown_table

INDEX_COLUMNS = [Column("suite", "suite"), Column("case", "case"), Column("reference", "reference"),
                 Column("ours", "ours"), Column("rel_error", "rel. error", "+.2%"), Column("mesh", "mesh"),
                 Column("seconds", "time [s]", ".1f"), Column("verdict", "verdict")]


def index_rows(results: list[SuiteResult], root: Path) -> list[dict]:
    """Rows of the index table; suite names link to their reports relative to ``root``."""
    rows = []
    for result in results:
        link = f"[{result.name}]({Path(os.path.relpath(result.report, root)).as_posix()})"
        for check in result.checks:
            rows.append(dict(suite=link, case=check.name, reference=check.criterion, ours=check.measured,
                             rel_error=check.rel_error, mesh=check.mesh or None, seconds=check.seconds,
                             verdict=f"**{check.verdict}**" if check.passed is False else check.verdict))
    return rows


def summary_line(results: list[SuiteResult]) -> str:
    """``"41 pass, 2 fail, 3 not run"`` over every check of ``results``."""
    checks = [c for r in results for c in r.checks]
    counts = {word: sum(c.verdict == word for c in checks) for word in ("PASS", "FAIL", "not run")}
    return f"{counts['PASS']} pass, {counts['FAIL']} fail, {counts['not run']} not run"


def write_index(root: Path, results: list[SuiteResult], level: str, total_s: float) -> str:
    """Write ``root/index.md`` for ``results`` of a run at ``level`` that took ``total_s`` seconds; return the text."""
    root = Path(root)
    suites = markdown_table(
        [dict(suite=r.name, verdict="PASS" if r else "**FAIL**", checks=len(r.checks), seconds=r.seconds,
              report=f"[{Path(os.path.relpath(r.report, root)).as_posix()}]"
                     f"({Path(os.path.relpath(r.report, root)).as_posix()})") for r in results],
        [Column("suite", "suite"), Column("verdict", "verdict"), Column("checks", "checks"),
         Column("seconds", "run time [s]", ".0f"), Column("report", "report")])
    text = "\n".join([
        f"# ddg_shell validation (level `{level}`)", "",
        f"Total run time {total_s:.0f} s; {summary_line(results)}. "
        "A verdict compares the measured value with the acceptance bound of the chapter's issue; "
        "'not run' means the level does not include the mesh or case the check needs.", "",
        suites, "", "## Every case", "", markdown_table(index_rows(results, root), INDEX_COLUMNS), ""])
    root.mkdir(parents=True, exist_ok=True)
    (root / "index.md").write_text(text)
    return text
