"""Mission fields by dotted path ("fleet.count", "predators.agents.*.v_max"): checking a path
against a mission's data and setting a value at it. Pure functions over JSON data."""

from __future__ import annotations

import copy
import difflib
from typing import Any

WILDCARD = "*"
"""A path part meaning every element of a list."""


def _kind(node: object) -> str:
    if isinstance(node, dict):
        return "an object"
    if isinstance(node, list):
        return "an array"
    return "a value"


def check_path(full: object, path: str) -> str | None:
    """Why `path` names no field of the mission data `full` (every field present, defaults
    included), or None if it does. The reason names the bad part and, if close, a suggestion."""
    parts = path.split(".")
    node: Any = full
    done: list[str] = []
    for part in parts:
        where = ".".join(done) or "the mission"
        if isinstance(node, dict):
            if part not in node:
                close = difflib.get_close_matches(part, [str(k) for k in node], n=1)
                hint = f" (did you mean {'.'.join([*done, close[0]])!r}?)" if close else ""
                return f"{where} has no field {part!r}{hint}"
            node = node[part]
        elif isinstance(node, list):
            if part == WILDCARD:
                if not node:
                    return f"{where} is an empty array: '*' selects nothing"
                node = node[0]
            elif part.isdigit() and int(part) < len(node):
                node = node[int(part)]
            else:
                return f"{where} is an array of {len(node)}: use '*' or an index below {len(node)}"
        else:
            return f"{where} is {_kind(node)}, it has no field {part!r}"
        done.append(part)
    if isinstance(node, dict | list):
        return f"{path} is {_kind(node)}: an axis sets a value (name one of its fields)"
    return None


def set_path(data: dict[str, Any], full: dict[str, Any], path: str, value: object) -> None:
    """Set `value` at `path` in the mission data `data` as written (in place). A part missing
    from `data` is created: an empty object (the mission fills in its defaults) or a copy of
    `full`'s array; the path must pass `check_path` against `full`."""
    parts = path.split(".")
    node: Any = data
    ref: Any = full
    for i, part in enumerate(parts):
        last = i == len(parts) - 1
        if isinstance(node, list):
            indices = range(len(node)) if part == WILDCARD else [int(part)]
            rest = ".".join(parts[i + 1 :])
            for j in indices:
                if last:
                    node[j] = value
                else:
                    set_path(node[j], ref[min(j, len(ref) - 1)], rest, value)
            return
        if last:
            node[part] = value
            return
        if part not in node:
            node[part] = copy.deepcopy(ref[part]) if isinstance(ref[part], list) else {}
        node, ref = node[part], ref[part]


def with_values(
    data: dict[str, Any], full: dict[str, Any], values: dict[str, object]
) -> dict[str, Any]:
    """A copy of the mission data `data` with each path of `values` set to its value."""
    out = copy.deepcopy(data)
    for path, value in values.items():
        set_path(out, full, path, value)
    return out
