"""The validation suites: one module per thesis chapter (and ``stability``), each exposing
``run(level, out_dir) -> post.report.SuiteResult`` and writing ``out_dir/<suite>/report.md``.

They ship inside the package, so ``ddg-shell validate`` works from an installed wheel as well as
from an editable install; ``python -m ddg_shell.validation.<module>`` runs a module's own command line
where it has one (ch4 branches, ch5 cells).
"""
