"""Loading a case: read the TOML, apply ``--set`` overrides, explain validation errors, find LIGGGHTS."""

from __future__ import annotations

import copy
import difflib
import hashlib
import json
import os
import shutil
import tomllib
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from pydantic import BaseModel, ValidationError

from cotcal.config.calibration import check_calibration_ranges
from cotcal.config.case import Case, case_hash, case_path
from cotcal.config.custom import check_custom_files
from cotcal.errors import ConfigError, MissingExecutable


def _format_location(loc: tuple) -> str:
    return ".".join(str(part) for part in loc if not str(part).startswith("function-"))


def _model_at(loc: tuple) -> type[BaseModel] | None:
    """The pydantic model whose field list applies at ``loc`` (for "did you mean" hints)."""
    model: Any = Case
    for part in loc:
        if not (isinstance(model, type) and issubclass(model, BaseModel)):
            return None
        field = model.model_fields.get(str(part))
        if field is None:
            continue  # a dict key (material name) or list index: stay on the value model
        annotation = field.annotation
        candidates = [annotation, *getattr(annotation, "__args__", ())]
        nxt = None
        for cand in candidates:
            for sub in [cand, *getattr(cand, "__args__", ())]:
                if isinstance(sub, type) and issubclass(sub, BaseModel):
                    nxt = sub
        if nxt is None:
            return None
        model = nxt
    return model if isinstance(model, type) and issubclass(model, BaseModel) else None


def _describe_error(err: dict) -> str:
    loc = tuple(err["loc"])
    key = _format_location(loc) or "(top level)"
    found = err.get("input")
    kind = err["type"]
    if kind == "extra_forbidden":
        parent = _model_at(loc[:-1])
        hint = ""
        if parent is not None:
            close = difflib.get_close_matches(str(loc[-1]), list(parent.model_fields), n=1)
            if close:
                hint = f" — did you mean `{close[0]}`?"
            allowed = ", ".join(parent.model_fields)
            return f"key `{key}` is not known{hint} Allowed here: {allowed}."
        return f"key `{key}` is not known{hint}."
    if kind == "missing" and loc and isinstance(loc[-1], int):
        return f"key `{_format_location(loc[:-1])}` has too few entries (entry {loc[-1]} is missing)."
    if kind == "missing":
        return f"key `{key}` is missing; add it (see cases/cotton.toml for an example)."
    if kind == "value_error" and not loc:  # a whole-case check: its message names the keys
        return err["msg"].removeprefix("Value error, ") + "."
    if kind == "value_error" and isinstance(found, dict):  # a table's own check says what is wrong
        return f"key `{key}`: " + err["msg"].removeprefix("Value error, ") + "."
    shown = repr(found) if not isinstance(found, dict) else "a table"
    expected = err["msg"].removeprefix("Value error, ").removeprefix("Input should be ")
    return f"key `{key}`: found {shown}; expected {expected}."


def parse_overrides(assignments: list[str] | None) -> list[tuple[str, Any]]:
    """Parse ``--set dotted.key=value`` strings; the value is read as TOML, else as a string
    (``none`` for an optional table removes it, e.g. ``tests.spread.second_value=none``)."""
    parsed = []
    for item in assignments or []:
        if "=" not in item:
            raise ConfigError(f"--set {item!r}: expected KEY=VALUE, e.g. --set tests.drop.duration=0.5")
        key, raw = item.split("=", 1)
        try:
            value = tomllib.loads(f"v = {raw}")["v"]
        except tomllib.TOMLDecodeError:
            value = raw
        parsed.append((key.strip(), value))
    return parsed


def _apply_override(data: dict, key: str, value: Any, source: str) -> None:
    node: Any = data
    parts = key.split(".")
    for part in parts[:-1]:
        if isinstance(node, list):
            try:
                node = node[int(part)]
            except (ValueError, IndexError):
                raise ConfigError(
                    f"{source}: --set {key}: `{part}` is not a valid index of a list of {len(node)}"
                ) from None
            continue
        node = node.setdefault(part, {})
        if not isinstance(node, dict | list):
            raise ConfigError(f"{source}: --set {key}: `{part}` is a value, not a table")
    last = parts[-1]
    if isinstance(node, list):
        node[int(last)] = value
    elif isinstance(value, str) and value.lower() == "none" and (
            node.get(last) is None or isinstance(node.get(last), dict)):
        node[last] = None  # `--set tests.spread.identification=none`: drop an optional table
    else:
        node[last] = value


def calibrated_overrides(summary_paths: list[str | os.PathLike] | None) -> list[str]:
    """``--set`` assignments that apply the calibrated values of earlier campaigns.

    Each summary.json holds ``"calibrated": {"residue-steel.restitution": 0.343, ...}``.
    """
    assignments = []
    for path in summary_paths or []:
        path = Path(path)
        if path.is_dir():
            path = path / "summary.json"
        try:
            calibrated = json.loads(path.read_text()).get("calibrated", {})
        except FileNotFoundError:
            raise ConfigError(f"--use {path}: no such summary (run that campaign first)") from None
        except (json.JSONDecodeError, AttributeError):
            raise ConfigError(f"--use {path}: not a cotcal summary.json") from None
        for key, value in calibrated.items():
            # a calibration declared in the case names full keys (tests.…, materials.…)
            full = key if key.split(".")[0] in ("pairs", "materials", "tests") else f"pairs.{key}"
            assignments.append(f"{full}={value!r}")
    return assignments


def _orient_pair_keys(data: dict, key: str) -> str:
    """Map ``pairs.b-a.x`` to the case's own spelling ``pairs.a-b.x``."""
    parts = key.split(".")
    if len(parts) >= 2 and parts[0] == "pairs" and parts[1] not in data.get("pairs", {}):
        a, _, b = parts[1].partition("-")
        if f"{b}-{a}" in data.get("pairs", {}):
            parts[1] = f"{b}-{a}"
    return ".".join(parts)


def load_case(path: str | os.PathLike, overrides: list[str] | None = None) -> Case:
    """Read, override and validate a case file.

    Raises
    ------
    ConfigError
        With one paragraph naming the file, the key(s), what was found and what was expected.
    """
    path = Path(path)
    try:
        raw = path.read_bytes()
    except FileNotFoundError:
        raise ConfigError(f"{path}: case file not found (cases/cotton.toml is the example)") from None
    except OSError as err:
        raise ConfigError(f"{path}: cannot read the case file ({err.strerror})") from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as err:
        raise ConfigError(
            f"{path}: not UTF-8 text (byte {err.start}); save the case file as UTF-8"
        ) from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise ConfigError(f"{path}: not valid TOML: {err}") from None
    for key, value in parse_overrides(overrides):
        _apply_override(data, _orient_pair_keys(data, key), value, str(path))
    try:
        case = Case.model_validate(data)
    except ValidationError as err:
        problems = [_describe_error(e) for e in err.errors()]
        shown = problems[:5]
        more = f" (+{len(problems) - 5} more)" if len(problems) > 5 else ""
        raise ConfigError(f"{path}: " + " ".join(shown) + more) from None
    object.__setattr__(case, "_path", str(path))
    object.__setattr__(case, "_hash", hashlib.sha1(json.dumps(data, sort_keys=True).encode()).hexdigest())
    object.__setattr__(case, "_raw", data)  # case_at re-applies overrides to the file's own text
    check_custom_files(case, path)
    check_calibration_ranges(case, path, case_at)
    return case


def case_with(case: Case, overrides: Mapping[str, Any], *, source: str) -> Case:
    """A copy of ``case`` with dotted-key ``overrides`` applied and validated again (a variant of
    the case inside a campaign, e.g. a sensitivity check's wrong parameters); ``source`` names
    where the overrides come from in the error message."""
    return _variant(case, case.model_dump(mode="python"), overrides, source)


def _variant(case: Case, data: dict, overrides: Mapping[str, Any], source: str) -> Case:
    """``data`` (a copy of the case's) with ``overrides`` applied, validated, and stamped with
    the case's path and a hash of the case and the overrides."""
    for key, value in overrides.items():
        _apply_override(data, _orient_pair_keys(data, key), value, source)
    try:
        variant = Case.model_validate(data)
    except ValidationError as err:
        problems = [_describe_error(e) for e in err.errors()]
        raise ConfigError(f"{source}: " + " ".join(problems[:5])) from None
    object.__setattr__(variant, "_path", case_path(case))
    digest = hashlib.sha1((case_hash(case) + json.dumps(dict(overrides), sort_keys=True)).encode())
    object.__setattr__(variant, "_hash", digest.hexdigest())
    return variant


def case_at(case: Case, overrides: Mapping[str, Any], *, source: str) -> Case:
    """``case`` with dotted-key ``overrides`` applied to the case file's own data (as ``--set``
    does) and validated again: unlike :func:`case_with`, a ``values.<key>`` a custom test's meshes
    or responses refer to changes them too. A case not read from a file falls back to
    :func:`case_with`."""
    raw = getattr(case, "_raw", None)
    if raw is None:
        return case_with(case, overrides, source=source)
    data = copy.deepcopy(raw)
    variant = _variant(case, data, overrides, source)
    object.__setattr__(variant, "_raw", data)
    return variant


def resolve_executable(explicit: str | None = None, case: Case | None = None) -> str:
    """Find LIGGGHTS: ``--liggghts``, then ``$COTCAL_LIGGGHTS``, then the case, then ``PATH``."""
    candidates = [
        ("--liggghts", explicit),
        ("COTCAL_LIGGGHTS", os.environ.get("COTCAL_LIGGGHTS")),
        ("[liggghts] executable", case.liggghts.executable if case else None),
        ("PATH", "liggghts"),
    ]
    for origin, candidate in candidates:
        if not candidate:
            continue
        found = shutil.which(candidate)
        if found:
            return found
        if origin != "PATH" and origin != "[liggghts] executable":
            raise MissingExecutable(
                f"LIGGGHTS executable {candidate!r} (from {origin}) not found or not executable"
            )
    raise MissingExecutable(
        "LIGGGHTS not found (looked at --liggghts, $COTCAL_LIGGGHTS, the case's [liggghts] "
        "executable and PATH). Install it with `sudo apt-get install -y liggghts` or `make setup`."
    )

