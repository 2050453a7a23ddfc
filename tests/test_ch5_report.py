"""Chapter 5 report helpers on synthetic cells: the Table 5.2 comparison paragraph."""

import importlib


def test_table_5_2_summary_counts_status_pairs_and_compares_C():
    ch5 = importlib.import_module("ddg_shell.validation.ch5_topopt")
    rows = [dict(status="ok", spec="0.400", C=0.380), dict(status="ok", spec="0.500", C=0.560),
            dict(status="ok", spec="infeasible", C=0.45), dict(status="infeasible", spec="0.421", C=0.6),
            dict(status="inactive", spec="inactive", C=None)]
    text = ch5.table_5_2_summary(rows)
    assert text.startswith("5 cells; status ours / spec: ")
    assert "inactive / inactive: 1" in text and "infeasible / ok: 1" in text
    assert "ok / infeasible: 1" in text and "ok / ok: 2" in text
    # C against the spec where both have a design: -5 % and +12 %; median +3.5 %, one within 10 %
    assert "(2 cells)" in text and "+3.5% (median; range -5.0% to +12.0%)" in text
    assert text.endswith("1 within 10%.")
