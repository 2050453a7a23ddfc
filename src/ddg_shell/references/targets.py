"""The thesis's published figures (``thesis_targets.json``), for the validation suites to compare with.

Lookup order: ``$DDG_SHELL_TARGETS``; ``shared/reference/thesis_targets.json``
in the working directory or any folder above it, or above this package (the
project's canonical copy, next to the specification); else the copy shipped
with the package (identical at release time), so a clean clone validates too.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

_BUNDLED = Path(__file__).with_name("thesis_targets.json")


def thesis_targets_path() -> Path:
    """Location of ``thesis_targets.json`` (see the module docstring for the order)."""
    if os.environ.get("DDG_SHELL_TARGETS"):
        return Path(os.environ["DDG_SHELL_TARGETS"])
    for start in (Path.cwd().resolve(), Path(__file__).resolve()):
        for folder in (start, *start.parents):
            candidate = folder / "shared" / "reference" / "thesis_targets.json"
            if candidate.exists():
                return candidate
    return _BUNDLED


def thesis_targets(key: str | None = None) -> dict:
    """The parsed targets, or the entry ``key`` of them."""
    data = json.loads(thesis_targets_path().read_text())
    return data if key is None else data[key]
