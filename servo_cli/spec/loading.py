"""Reading spec files: TOML decoding, ``--set`` overrides, validation, the shipped specs.

``spec_path`` finds an experiment by id in a folder of specs (``servo_cli.defaults``: the
shipped ones, or ``--experiments``) or takes a path to a ``.toml`` file; ``load`` reads,
overrides and validates it (``servo_cli.spec.schema.ExperimentSpec``).
"""

from __future__ import annotations

import copy
import difflib
import tomllib
from pathlib import Path
from typing import Any

from pydantic import ValidationError

from servo_cli.defaults import experiments_dir, spec_files, sweeps_dir
from servo_cli.errors import SpecError
from servo_cli.spec.schema import ExperimentSpec
from servo_cli.spec.sweep_schema import SweepSpec
from servo_cli.spec.validation_errors import TOP_LEVEL, describe_error, format_error


def parse_override(item: str) -> tuple[list[str], Any]:
    """Split ``key.path=value`` into its path and a TOML-typed value (string as fallback)."""
    if "=" not in item:
        raise SpecError(f"--set {item!r}: expected key.path=value")
    key, raw = item.split("=", 1)
    if not key.strip():
        raise SpecError(f"--set {item!r}: no key before '=' (expected key.path=value)")
    if not all(part.strip() for part in key.split(".")):
        raise SpecError(f"--set {item!r}: an empty key in {key.strip()!r}")
    if "\n" in raw or "\r" in raw:
        raise SpecError(f"--set {item!r}: one value per --set (no line breaks)")
    if key.strip() == "id":
        raise SpecError("--set id=...: a variant keeps its experiment's id; write a spec file")
    try:
        value = tomllib.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError:
        value = raw
    return key.strip().split("."), value


def _entries(node: list[Any], part: str, item: str) -> list[Any]:
    """The entries of a list that ``part`` of a --set path names: by name, else by kind (if
    unique: analyses.datasheet), else by index (analyses.0)."""
    matches = [r for r in node if isinstance(r, dict) and r.get("name") == part]
    if not matches:
        matches = [r for r in node if isinstance(r, dict) and r.get("kind") == part]
        if len(matches) > 1:
            raise SpecError(f"--set {item}: {len(matches)} entries of kind {part!r}; use the index")
    if not matches and part.isdigit() and int(part) < len(node):
        matches = [node[int(part)]]
    return matches


def value_at(data: dict[str, Any], path: str) -> Any:
    """The value of spec data (``spec.resolved``) at a --set path, or None where it has none."""
    node: Any = data
    for part in path.split("."):
        if isinstance(node, list):
            matches = _entries(node, part, path)
            node = matches[0] if matches else None
        elif isinstance(node, dict):
            node = node.get(part)
        else:
            return None
    return node


def _apply(data: dict[str, Any], path: list[str], value: Any, item: str) -> None:
    node: Any = data
    for i, part in enumerate(path[:-1]):
        if isinstance(node, list):
            matches = _entries(node, part, item)
            if not matches:
                names = [str(r.get("name") or r.get("kind")) for r in node if isinstance(r, dict)]
                raise SpecError(
                    f"--set {item}: no entry named {part!r} in "
                    f"{'.'.join(path[:i])} (entries: {', '.join(names)})"
                )
            node = matches[0]
        else:
            node = node.setdefault(part, {})
            if not isinstance(node, dict | list):
                raise SpecError(f"--set {item}: {'.'.join(path[: i + 1])} is not a section")
    if not isinstance(node, dict):
        where = ".".join(path[:-1])
        raise SpecError(f"--set {item}: {where} is a list; name an entry ({where}.NAME.key=value)")
    node[path[-1]] = value


def spec_path(exp_id: str, directory: Path | None = None) -> Path:
    """Return the spec file of experiment ``exp_id`` (or a path to a .toml file) or raise."""
    if exp_id.endswith(".toml"):
        path = Path(exp_id)
        if path.exists() and not path.is_file():
            raise SpecError(f"{exp_id!r} is not a regular file")
        if not path.is_file():
            raise SpecError(f"no spec file {exp_id!r}")
        return path
    directory = directory or experiments_dir()
    path = directory / f"{exp_id}.toml"
    if not path.is_file():
        known = [p.stem for p in spec_files(directory)]
        near = difflib.get_close_matches(exp_id, known, n=1, cutoff=0.6)
        nearest = f"nearest: {', '.join(near)}; " if near else ""
        raise SpecError(f"unknown experiment {exp_id!r} ({nearest}known: {', '.join(known)})")
    return path


def read(path: Path) -> dict[str, Any]:
    """Return the raw TOML data of a spec file (not yet validated).

    Raises
    ------
    SpecError
        The file cannot be read, is not UTF-8 text, is not TOML, or nests too deeply.
    """
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise SpecError(f"{path}: cannot read: {exc.strerror or exc}") from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise SpecError(
            f"{path}: not UTF-8 text (byte 0x{raw[exc.start]:02x} at offset {exc.start})"
        ) from None
    if "\x00" in text:
        raise SpecError(f"{path}: not a text file (it holds NUL bytes)")
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise SpecError(f"{path}: not valid TOML: {exc}") from None
    except RecursionError:
        raise SpecError(f"{path}: not valid TOML: arrays or tables nested too deeply") from None


def validate(
    data: dict[str, Any],
    source: str,
    overrides: list[str] | None = None,
    seed: int | None = None,
    varied: list[str] | None = None,
) -> ExperimentSpec:
    """Apply ``key.path=value`` overrides and a seed to raw spec data, then validate it.

    Parameters
    ----------
    data : dict
        Raw spec data (``read``); it is not modified.
    source : str
        Where the data came from, for error messages.
    overrides : list of str
        ``key.path=value`` items; a run is addressed by name (``runs.opt.controller.t1=1.6``),
        an unnamed list entry by its kind if unique (``analyses.datasheet.rel_tol=0.05``) or by
        index (``analyses.0.rel_tol=0.05``). An error in an overridden value names the override.
    seed : int, optional
        Replaces the spec's seed.
    varied : list of str, optional
        Further ``key.path=value`` items, a sweep's point (named ``--vary`` in errors).
    """
    labelled = [("--set", i) for i in overrides or []] + [("--vary", i) for i in varied or []]
    try:
        data = copy.deepcopy(data)
        for _, item in labelled:
            key_path, value = parse_override(item)
            _apply(data, key_path, value, item)
        if seed is not None:
            data["seed"] = seed
        return ExperimentSpec.model_validate(data)
    except ValidationError as exc:
        loc, msg = describe_error(exc, data, ExperimentSpec)
        if seed is not None and loc == "seed":  # the seed given on the command line
            raise SpecError(f"--seed {seed}: {msg}") from None
        # an error in a value given on the command line names the --set item that gave it
        given = [(o, i) for o, i in labelled if _covers(i.split("=", 1)[0].strip(), loc)]
        if given and given[-1][1].split("=", 1)[0].strip() == loc:
            raise SpecError(f"{given[-1][0]} {given[-1][1]}: {msg}") from None
        where = f"{given[-1][0]} {given[-1][1]}" if given else source
        raise SpecError(
            f"{where}: {msg}" if loc == TOP_LEVEL else f"{where}: {loc}: {msg}"
        ) from None
    except RecursionError:
        raise SpecError(f"{source}: values nested too deeply") from None


def _covers(key: str, loc: str) -> bool:
    """Whether an override of ``key`` is where an error at ``loc`` comes from.

    One holds the other: ``rig.dead_zon`` and ``rig.dead_zon``, or ``runs.mv.controller`` and
    ``runs.mv.controller.law``.
    """
    return loc == key or loc.startswith(key + ".") or key.startswith(loc + ".")


def load(path: Path, overrides: list[str] | None = None, seed: int | None = None) -> ExperimentSpec:
    """Load, override and validate a spec file (``read`` then ``validate``)."""
    return validate(read(path), str(path), overrides, seed)


def load_sweep(name: str) -> SweepSpec:
    """Load and validate the built-in sweep ``name`` or raise ``SpecError``."""
    path = sweeps_dir() / f"{name}.toml"
    try:
        return SweepSpec.model_validate(read(path))
    except ValidationError as exc:
        raise SpecError(format_error(str(path), exc, model=SweepSpec)) from None
