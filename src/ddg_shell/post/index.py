"""The summary index of a validation run: one row per acceptance check of every suite (``DIR/index.md``).

Each row shows the suite (linked to its report), the case, the reference
(the acceptance criterion), our measured value, the relative error where the
check carries numbers, the mesh, the case's run time and the verdict.  Every
suite run saves ``DIR/<suite>/result.json``; the index is rebuilt from all
of them, so re-running one suite keeps the others' rows.
"""

from __future__ import annotations

import os
from pathlib import Path

from ..checkpoint import atomic_write_text
from .report import Column, SuiteResult, markdown_table

INDEX_COLUMNS = [Column("suite", "suite"), Column("case", "case"), Column("basis", "basis"), Column("reference", "reference"),
                 Column("ours", "ours"), Column("rel_error", "rel. error", "+.2%"), Column("mesh", "mesh"),
                 Column("seconds", "time [s]", ".1f"), Column("verdict", "verdict")]


def index_rows(results: list[SuiteResult], root: Path) -> list[dict]:
    """Rows of the index table; suite names link to their reports relative to ``root``."""
    rows = []
    for result in results:
        link = f"[{result.name}]({Path(os.path.relpath(result.report, root)).as_posix()})"
        for check in result.checks:
            rows.append(dict(suite=link, case=check.name, basis=check.basis or None, reference=check.criterion,
                             ours=check.measured,
                             rel_error=check.rel_error, mesh=check.mesh or None, seconds=check.seconds,
                             verdict=f"**{check.verdict}**" if check.failed else check.verdict))
    return rows


def summary_line(results: list[SuiteResult]) -> str:
    """``"41 pass, 2 fail, 3 not run"`` over every check of ``results``."""
    checks = [c for r in results for c in r.checks]
    counts = {word: sum(c.verdict == word for c in checks) for word in ("PASS", "FAIL", "not run")}
    informative = sum(not c.gated and c.passed is False for c in checks)
    return (f"{counts['PASS']} pass, {counts['FAIL']} fail, {counts['not run']} not run"
            + (f", {informative} informative failure{'s' * (informative != 1)} (not gated)" if informative else ""))


def collect(root: Path, order) -> tuple[list[SuiteResult], dict]:
    """The suite results saved under ``root`` (``root/<suite>/result.json``), in ``order``, and their levels."""
    results, levels = [], {}
    for name in order:
        path = Path(root) / name / "result.json"
        if path.exists():
            result, levels[name] = SuiteResult.load(path)
            results.append(result)
    return results, levels


def write_index(root: Path, results: list[SuiteResult], levels: dict, total_s: float | None = None) -> str:
    """Write ``root/index.md`` for ``results`` (``levels``: suite name -> level it ran at); return the text.

    ``total_s``: wall time of the run that wrote the index (None: only the suites' own times are shown).
    """
    root = Path(root)
    rel = {r.name: Path(os.path.relpath(r.report, root)).as_posix() for r in results}
    suites = markdown_table(
        [dict(suite=r.name, level=levels.get(r.name, "?"), verdict="PASS" if r else "**FAIL**", checks=len(r.checks),
              seconds=r.seconds, report=f"[{rel[r.name]}]({rel[r.name]})") for r in results],
        [Column("suite", "suite"), Column("level", "level"), Column("verdict", "verdict"), Column("checks", "checks"),
         Column("seconds", "run time [s]", ".0f"), Column("report", "report")])
    kinds = sorted(set(levels.get(r.name, "?") for r in results))
    timing = f"Total run time {total_s:.0f} s" if total_s is not None else \
        f"Suite run times add up to {sum(r.seconds for r in results):.0f} s"
    text = "\n".join([
        f"# ddg_shell validation (level {', '.join(f'`{k}`' for k in kinds)})", "",
        f"{timing}; {summary_line(results)}. "
        "A verdict compares the measured value with the acceptance bound of the chapter's issue; "
        "'not run' means the level does not include the mesh or case the check needs; "
        "an informative check (a ruling's 'a failure here is informative') shows its verdict but does not gate. "
        "The basis column says what each value is compared with.", "",
        suites, "", "## Every case", "", markdown_table(index_rows(results, root), INDEX_COLUMNS), ""])
    atomic_write_text(root / "index.md", text)
    return text
