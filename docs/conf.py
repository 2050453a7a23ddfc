"""Sphinx configuration of the ddg_shell documentation: ``sphinx-build -W -b html docs docs/_build``."""

import re

import ddg_shell

project = "ddg_shell"
author = "ddg_shell developers"
release = version = ddg_shell.__version__

extensions = ["sphinx.ext.autodoc", "sphinx.ext.napoleon", "sphinx.ext.mathjax"]
napoleon_numpy_docstring = True
napoleon_google_docstring = False
napoleon_use_rtype = False
autodoc_member_order = "bysource"
autodoc_typehints = "none"  # the docstrings state types, shapes and units
autodoc_default_options = {"members": True, "show-inheritance": True}
default_role = "literal"  # `name` in docstrings reads as code
exclude_patterns = ["_build"]
html_theme = "alabaster"
suppress_warnings = ["ref.python"]  # a type name such as ``n`` that several classes define as an attribute

_SEGMENTS = re.compile(r"(``.*?``|`[^`]*`)")


def _escape_bars(app, what, name, obj, options, lines):
    """Escape ``|`` outside literals: the docstrings write absolute values ``|M|``, not substitutions."""
    for i, line in enumerate(lines):
        if "|" in line and not line.lstrip().startswith(("| ", "+-", "+=")):  # keep tables, line blocks
            lines[i] = "".join(part if part.startswith("`") else part.replace("|", r"\|")
                               for part in _SEGMENTS.split(line))


def setup(app):
    app.connect("autodoc-process-docstring", _escape_bars)
