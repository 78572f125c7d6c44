"""Validation errors as one line: the source, the key path as the user wrote it, what was
expected, and for an unknown key the nearest valid ones.

Nothing here knows the spec's models: the caller passes the model that failed, and the key
path is walked through its fields.
"""

from __future__ import annotations

import difflib
import typing
from typing import Any

from pydantic import BaseModel, ValidationError


def format_error(
    source: str, err: ValidationError, data: Any = None, model: type[BaseModel] | None = None
) -> str:
    """Return a pydantic error as one line: the source, the key path and what was expected."""
    loc, msg = describe_error(err, data, model)
    return f"{source}: {msg}" if loc == TOP_LEVEL else f"{source}: {loc}: {msg}"


def describe_error(
    err: ValidationError, data: Any = None, model: type[BaseModel] | None = None
) -> tuple[str, str]:
    """Return the key path and the message (with the further errors) of an error.

    With the raw ``data`` that failed, a run or plot is named by its name as ``--set`` addresses
    it (``runs.mv.controller.law``, not ``runs.0...``); with the ``model`` that failed, an
    unknown key comes with the nearest keys of its table.
    """
    loc, msg, extra = first_error(err, data, model)
    if msg.startswith(SUBPATH):  # a nested table's own path (``_registered``) continues the key
        sub, _, msg = msg[1:].partition(": ")
        loc = f"{loc}.{sub}" if loc != TOP_LEVEL else sub
    return loc, f"{msg}{extra}"


TOP_LEVEL = "(top level)"
"""The key path of an error of the whole spec (a cross-field check): not shown."""

SUBPATH = "@"
"""Marks a message that starts with the key path inside the value that failed."""


def first_error(
    err: ValidationError, data: Any = None, model: type[BaseModel] | None = None
) -> tuple[str, str, str]:
    """Return the key path and message of the first error, and the others (" (also: ...)")."""
    # a typo'd key also makes its correct spelling "missing": name the typo first
    errors = sorted(err.errors(), key=lambda e: e["type"] != "extra_forbidden")
    described = [_one(e, data, model) for e in errors]
    loc, msg = described[0]
    others = [f"{m}" if lc == TOP_LEVEL else f"{lc}: {m}" for lc, m in described[1:]]
    extra = f" (also: {'; '.join(dict.fromkeys(others))})" if others else ""
    return loc, msg, extra


def _one(error: Any, data: Any, model: type[BaseModel] | None) -> tuple[str, str]:
    """The key path (runs and plots by name) and the message of one pydantic error."""
    parts = list(error["loc"])
    known = _keys_at(model, parts[:-1])
    if len(parts) > 1 and parts[0] in ("runs", "plots") and isinstance(parts[1], int):
        entries = data.get(parts[0]) if isinstance(data, dict) else None
        if isinstance(entries, list) and parts[1] < len(entries):
            name = entries[parts[1]].get("name") if isinstance(entries[parts[1]], dict) else None
            if isinstance(name, str) and name:
                parts[1] = name
    loc = ".".join(_key(p) for p in parts) or TOP_LEVEL
    msg = " ".join(error["msg"].removeprefix("Value error, ").split())
    if error["type"] == "extra_forbidden":
        near = difflib.get_close_matches(str(parts[-1]), known, n=2, cutoff=0.6)
        if near:
            msg = f"unknown key (a typo? nearest: {', '.join(near)})"
        elif known:
            msg = f"unknown key (keys here: {', '.join(known)})"
        else:
            msg = "unknown key (a typo?)"
    return loc, msg


def _keys_at(model: type[BaseModel] | None, parts: list[Any]) -> list[str]:
    """The keys of the table at error location ``parts`` under ``model`` ([] if unknown)."""
    for part in parts:
        if model is None:
            return []
        if isinstance(part, int):  # an entry of a list: the same model
            continue
        field = model.model_fields.get(str(part))
        model = _model_in(field.annotation) if field is not None else None
    return list(model.model_fields) if model is not None else []


def _model_in(annotation: Any) -> type[BaseModel] | None:
    """The model an annotation holds: itself, or inside list[...], X | None, Annotated[...]."""
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return annotation
    for arg in typing.get_args(annotation):
        found = _model_in(arg)
        if found is not None:
            return found
    return None


def _key(part: object) -> str:
    """A key of an error location as the user wrote it, quoted if it is not plain text."""
    text = str(part)
    plain = text and text.isprintable() and text.strip() == text and "." not in text
    return text if plain else repr(text)
