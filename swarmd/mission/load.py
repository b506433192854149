"""Read and validate missions, turning every failure into a ``MissionError`` whose problems read
``path.to[0].field: rule, got value``, one line each.

Mission text is validated as JSON in pydantic's strict mode: numbers must be JSON numbers and
booleans JSON booleans ("4" is not a float, "yes" not true); an integer is accepted for a float.
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any, NamedTuple

from pydantic import ValidationError
from pydantic_core import ErrorDetails

from swarmd.errors import MissionError
from swarmd.mission.model import FAULT_KINDS, LAYOUT_KINDS, RULE_ERROR, Mission, show

ROOT = "mission"
"""How a problem with the top-level object names its path."""

_TAGGED_UNIONS = {"layout": frozenset(LAYOUT_KINDS), "faults": frozenset(FAULT_KINDS)}
"""Keys holding a discriminated union (or a list of them): pydantic adds the tag to the
location, after the item's index for a list; we drop it."""
_RULE_TAGGED_UNIONS = {"faults": _TAGGED_UNIONS["faults"]}
"""The unions whose members raise rule errors of their own (a fault's window)."""


def format_path(loc: Iterable[str | int]) -> str:
    """('predators', 'agents', 0, 'v_max') -> 'predators.agents[0].v_max'; () -> 'mission'."""
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        else:
            out += f".{part}" if out else str(part)
    return out or ROOT


def _clean_loc(
    loc: tuple[str | int, ...], unions: dict[str, frozenset[str]]
) -> tuple[str | int, ...]:
    """Drop the union tag pydantic inserts after a discriminated-union key."""
    out: list[str | int] = []
    skip_tag_of: frozenset[str] | None = None
    for part in loc:
        if skip_tag_of is not None and part in skip_tag_of:
            skip_tag_of = None
            continue
        if skip_tag_of is not None and isinstance(part, int):  # an item of a list of unions
            out.append(part)
            continue
        skip_tag_of = unions.get(part) if isinstance(part, str) else None
        out.append(part)
    return tuple(out)


def _quoted_list(expected: object) -> str:
    """pydantic's "'a', 'b' or 'c'" -> "'a', 'b', 'c'"."""
    return str(expected).replace(" or ", ", ")


def _count(n: object, noun: str) -> str:
    """'1 item', '2 items'."""
    return f"{n} {noun}" if n == 1 else f"{n} {noun}s"


class _Error(NamedTuple):
    """The parts of a pydantic error a problem line is made of."""

    loc: tuple[str | int, ...]
    ctx: dict[str, Any]
    value: Any
    msg: str

    @property
    def path(self) -> str:
        """The error's location as a JSON path."""
        return format_path(self.loc)


def _missing(e: _Error) -> str:
    """A required key of an object, or an item of a fixed-length array, is absent."""
    parent, key = format_path(e.loc[:-1]), e.loc[-1] if e.loc else "?"
    if isinstance(key, int):
        return f"{parent}: item [{key}] is missing"
    return f"{parent}: required key '{key}' is missing"


def _tag_key(e: _Error) -> str:
    """The discriminator key of a tagged union ('kind')."""
    return str(e.ctx.get("discriminator", "kind")).strip("'")


def _tag_invalid(e: _Error) -> str:
    """The union's tag has a value no member has."""
    key = _tag_key(e)
    tag = e.value.get(key) if isinstance(e.value, dict) else e.ctx.get("tag")
    expected = _quoted_list(e.ctx.get("expected_tags", ""))
    return f"{e.path}.{key}: must be one of {expected}, got {show(tag)}"


def _length(noun: str, bound: str, limit_key: str) -> Callable[[_Error], str]:
    """'PATH: must have at least N items, got M' (or characters)."""

    def line(e: _Error) -> str:
        limit = _count(e.ctx.get(limit_key), noun)
        got = e.ctx.get("actual_length") if noun == "item" else show(e.value)
        return f"{e.path}: must have {bound} {limit}, got {got}"

    return line


def _must_be(rule: str) -> Callable[[_Error], str]:
    """'PATH: must be RULE, got VALUE'; RULE may name ctx keys, e.g. '>= {ge}'."""

    def line(e: _Error) -> str:
        ctx = {k: show(v) for k, v in e.ctx.items()}
        ctx["expected"] = _quoted_list(e.ctx.get("expected", ""))
        return f"{e.path}: must be {rule.format(**ctx)}, got {show(e.value)}"

    return line


_LINES: dict[str, Callable[[_Error], str]] = {
    RULE_ERROR: lambda e: f"{e.path}: {e.msg}",
    "missing": _missing,
    "extra_forbidden": lambda e: f"{e.path}: unknown key",
    "union_tag_invalid": _tag_invalid,
    "union_tag_not_found": lambda e: f"{e.path}: required key '{_tag_key(e)}' is missing",
    "too_short": _length("item", "at least", "min_length"),
    "too_long": _length("item", "at most", "max_length"),
    "string_too_short": _length("character", "at least", "min_length"),
    "string_too_long": _length("character", "at most", "max_length"),
    "string_pattern_mismatch": lambda e: (
        f"{e.path}: must match the pattern {e.ctx.get('pattern')!r}, got {show(e.value)}"
    ),
    "json_invalid": lambda e: f"{e.path}: not valid JSON: {e.ctx.get('error', e.msg)}",
    "greater_than": _must_be("> {gt}"),
    "greater_than_equal": _must_be(">= {ge}"),
    "less_than": _must_be("< {lt}"),
    "less_than_equal": _must_be("<= {le}"),
    "literal_error": _must_be("one of {expected}"),
    "finite_number": _must_be("a finite number"),
    "float_parsing": _must_be("a number"),
    "float_type": _must_be("a number"),
    "int_parsing": _must_be("an integer"),
    "int_type": _must_be("an integer"),
    "int_from_float": _must_be("an integer"),
    "bool_parsing": _must_be("true or false"),
    "bool_type": _must_be("true or false"),
    "string_type": _must_be("a string"),
    "tuple_type": _must_be("an array"),
    "list_type": _must_be("an array"),
    "dict_type": _must_be("an object"),
    "model_type": _must_be("an object"),
    "model_attributes_type": _must_be("an object"),
}
"""pydantic error type -> its problem line; any other type keeps pydantic's message."""


def format_error(error: ErrorDetails) -> str:
    """One pydantic error as one problem line."""
    kind = error["type"]
    # Our rule errors carry a tag only when raised inside a union member (a fault's window);
    # a layout's rules are raised outside it, and a layout's fields may be named as its tags.
    unions = _RULE_TAGGED_UNIONS if kind == RULE_ERROR else _TAGGED_UNIONS
    loc = _clean_loc(tuple(error["loc"]), unions)
    e = _Error(loc, dict(error.get("ctx") or {}), error["input"], error["msg"])
    line = _LINES.get(kind)
    return line(e) if line is not None else f"{e.path}: {e.msg}, got {show(e.value)}"


def _counts_failed_items(error: ErrorDetails, errors: list[ErrorDetails]) -> bool:
    """A too_short error on a list whose items failed: pydantic counts only the valid items."""
    loc = tuple(error["loc"])
    return error["type"] == "too_short" and any(
        len(other["loc"]) > len(loc) and tuple(other["loc"][: len(loc)]) == loc for other in errors
    )


def problems_of(error: ValidationError) -> list[str]:
    """Every problem of a validation error, in document order, without repeats or echoes."""
    errors = error.errors(include_url=False)
    lines = [format_error(e) for e in errors if not _counts_failed_items(e, errors)]
    return list(dict.fromkeys(lines))


def parse_mission(text: str, source: str = "<text>") -> Mission:
    """Validate mission JSON text; raise ``MissionError`` naming ``source`` on any problem."""
    try:
        json.loads(text)
    except json.JSONDecodeError as exc:
        problem = f"{source}: not valid JSON: {exc.msg} (line {exc.lineno}, column {exc.colno})"
        raise MissionError([problem], source) from None
    try:
        return Mission.model_validate_json(text, strict=True)
    except ValidationError as exc:
        raise MissionError(problems_of(exc), source) from None


def mission_from_data(data: object, source: str = "<data>") -> Mission:
    """Validate already-parsed JSON data (dicts, lists, numbers...) exactly as a file holding it
    would be validated."""
    try:
        text = json.dumps(data, allow_nan=False)
    except (TypeError, ValueError) as exc:
        raise MissionError([f"{source}: not representable as JSON: {exc}"], source) from None
    return parse_mission(text, source)


def load_mission(path: str | os.PathLike[str]) -> Mission:
    """Read and validate a mission file (UTF-8); only file-level problems name the file."""
    name = os.fspath(path)
    try:
        text = Path(path).read_bytes().decode("utf-8-sig")
    except OSError as exc:
        reason = exc.strerror or type(exc).__name__
        raise MissionError([f"{name}: cannot read: {reason}"], name) from None
    except UnicodeDecodeError as exc:
        problem = f"{name}: not UTF-8 text: {exc.reason} at byte {exc.start}"
        raise MissionError([problem], name) from None
    return parse_mission(text, name)
