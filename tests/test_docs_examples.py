"""The documentation's code runs: the tutorial and the "writing your own Form" guide (their python code blocks,
executed in order; each block asserts its result against a closed form), and ``help(ds.solve)`` lists every
linear solver name that ``get_linear_solver`` accepts."""

import re
from pathlib import Path

import pytest

import ddg_shell as ds
from ddg_shell.solvers.linear import get_linear_solver

DOCS = Path(__file__).resolve().parents[1] / "docs"
BLOCK = re.compile(r"^\.\. code-block:: python\n\n((?:    .*\n|\n)+)", re.MULTILINE)


def python_blocks(page: str) -> list[str]:
    """The python code blocks of a reStructuredText page, dedented."""
    text = (DOCS / page).read_text()
    return ["\n".join(line[4:] for line in block.splitlines()) for block in BLOCK.findall(text)]


@pytest.mark.parametrize("page, n_blocks", [("tutorial.rst", 6), ("custom_form.rst", 2)])
def test_page_code_runs(page, n_blocks, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # the tutorial writes a VTU file
    blocks = python_blocks(page)
    assert len(blocks) == n_blocks
    namespace = {}
    for block in blocks:
        exec(compile(block, f"{page} block", "exec"), namespace)
    if page == "custom_form.rst":
        gravity = [line for line in blocks[0].splitlines() if line.strip()]
        assert len(gravity[gravity.index("class Gravity(ds.Form):"):]) == 9  # the class: 8 lines below its head
    else:
        assert (tmp_path / "cantilever.vtu").is_file()


def test_help_of_solve_lists_every_linear_solver():
    with pytest.raises(ValueError) as err:
        get_linear_solver("no such solver")
    names = re.findall(r"'([a-z-]+)'", str(err.value).split("use", 1)[1])  # the names the error suggests
    aliases = ["direct", "amg-cg"]
    assert len(names) >= 4
    for name in names + aliases:
        if name != "pardiso":  # each name is accepted (pypardiso may be absent)
            get_linear_solver(name)
        assert f'"{name}"' in ds.solve.__doc__, name
