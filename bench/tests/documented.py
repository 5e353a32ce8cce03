"""The JSON shape the README documents for `tabletalk bench NAME --json`, and a check that a
real report has exactly those keys, nested ones included.

The README's block for a bench is valid JSON; ``{"...": ...}`` stands for "the same fields as
the entry documented in full beside it", and a list documents the fields of every item.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

README = Path(__file__).resolve().parents[2] / "README.md"
SAME_FIELDS = "..."


def documented_shape(bench: str) -> dict:
    """The JSON block under the README heading "### `tabletalk bench BENCH --json`"."""
    text = README.read_text()
    heading = f"### `tabletalk bench {bench} --json`"
    if heading not in text:
        raise AssertionError(f"README has no section {heading!r}")
    block = re.search(r"```json\n(.*?)```", text[text.index(heading) :], re.S)
    if block is None:
        raise AssertionError(f"README section {heading!r} has no ```json block")
    return json.loads(block.group(1))


def _template(doc: dict) -> object:
    """The entry documented in full among ``doc``'s values (the others say SAME_FIELDS)."""
    full = [v for v in doc.values() if not (isinstance(v, dict) and set(v) == {SAME_FIELDS})]
    if not full:
        raise AssertionError(f"no entry documented in full among {sorted(doc)}")
    return full[0]


def assert_documented_keys(bench: str, report: dict, keyed_by_run: tuple[str, ...] = ()) -> None:
    """``report`` has the README's keys at every level. ``keyed_by_run`` names the paths (like
    "retrieval") whose keys come from the run's arguments: each of their entries is checked
    against the documented entry instead."""
    _check(documented_shape(bench), report, bench, set(keyed_by_run))


def _check(doc: object, got: object, path: str, keyed: set[str]) -> None:
    where = path.partition("/")[2]
    if isinstance(doc, dict):
        assert isinstance(got, dict), f"{path}: documented an object, got {got!r}"
        if where in keyed:
            assert got, f"{path}: no entries"
            for key, value in got.items():
                _check(_template(doc), value, f"{path}/{key}", keyed)
            return
        assert set(got) == set(doc), (
            f"{path}: keys {sorted(got)} differ from the README's {sorted(doc)}"
        )
        for key, value in doc.items():
            if isinstance(value, dict) and set(value) == {SAME_FIELDS}:
                value = _template(doc)
            _check(value, got[key], f"{path}/{key}", keyed)
    elif isinstance(doc, list) and doc and isinstance(doc[0], dict):
        assert isinstance(got, list) and got, f"{path}: documented a list of objects, got {got!r}"
        for i, item in enumerate(got):
            _check(doc[0], item, f"{path}/{i}", keyed)
