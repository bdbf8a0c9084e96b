"""Read a scenario file, reporting every problem as ``file:line:col: field: message``.

Line numbers come from walking ``yaml.compose`` along each error's location, so a
message points at the offending value (or at the mapping that lacks a key).
"""

from __future__ import annotations

import csv
import difflib
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml
from pydantic import BaseModel, ValidationError

from radarplan.scenario import UNION_FIELDS, Loc, Scenario, TableRcsSpec, cross_checks


@dataclass(frozen=True)
class Problem:
    file: str
    line: int | None
    column: int | None
    field: str
    message: str

    def __str__(self) -> str:
        where = self.file if self.line is None else f"{self.file}:{self.line}:{self.column}"
        return f"{where}: {self.field}: {self.message}" if self.field else f"{where}: {self.message}"


class ScenarioError(Exception):
    """Raised with every problem found in a scenario file."""

    def __init__(self, problems: list[Problem]):
        self.problems = problems
        super().__init__("\n".join(str(p) for p in problems))


def load_scenario(path: str | Path, overrides: list[str] | None = None) -> Scenario:
    """Read and validate a scenario; ``overrides`` are ``key.path=value`` strings
    (list items by index, values in YAML syntax) applied before validation."""
    path = Path(path)
    text = _read_text(path)
    try:
        data = yaml.safe_load(text)
        root = yaml.compose(text, Loader=yaml.SafeLoader)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        reason = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        line, col = (mark.line + 1, mark.column + 1) if mark else (None, None)
        raise ScenarioError([Problem(str(path), line, col, "", f"YAML syntax error: {reason}")]) from None
    if data is None:
        raise ScenarioError([Problem(str(path), None, None, "", "file is empty")])
    if not isinstance(data, dict):
        raise ScenarioError([Problem(str(path), 1, 1, "", "the top level must be a mapping "
                                     f"of fields (got a {type(data).__name__})")])
    duplicates = _duplicate_keys(root, str(path))
    if duplicates:
        raise ScenarioError(duplicates)
    for item in overrides or ():
        _apply_override(data, item, str(path))
    try:
        scenario = Scenario.model_validate(data)
    except ValidationError as exc:
        raise ScenarioError([_problem_from_pydantic(err, root, str(path))
                             for err in _without_typo_twins(exc.errors())]) from None
    issues = cross_checks(scenario)
    if isinstance(scenario.uav.rcs, TableRcsSpec):
        issues += _load_rcs_table(scenario.uav.rcs, path.parent)
    if issues:
        raise ScenarioError([_located(root, str(path), loc, msg) for loc, msg in issues])
    return scenario


def _apply_override(data: dict, item: str, file: str) -> None:
    key, sep, raw = item.partition("=")
    parts = [p for p in key.strip().split(".") if p]

    def fail(message: str) -> ScenarioError:
        return ScenarioError([Problem(file, None, None, key.strip() or "--set", message)])

    if not sep or not parts:
        raise fail(f"--set needs key.path=value (got {item!r})")
    try:
        value = yaml.safe_load(raw)
    except yaml.YAMLError:
        raise fail(f"--set value {raw!r} is not valid YAML") from None
    node = data
    for i, part in enumerate(parts):
        last = i == len(parts) - 1
        if isinstance(node, list):
            if not part.isdigit() or int(part) >= len(node):
                raise fail(f"--set: no item {part!r} in a list of {len(node)}")
            if last:
                node[int(part)] = value
            else:
                node = node[int(part)]
        elif isinstance(node, dict):
            if last:
                node[part] = value
            else:
                node = node.setdefault(part, {})
        else:
            raise fail(f"--set: {'.'.join(parts[:i])} is not a mapping or list")


def _read_text(path: Path) -> str:
    def fail(message: str) -> ScenarioError:
        return ScenarioError([Problem(str(path), None, None, "", message)])

    if not path.exists():
        raise fail("no such file")
    if path.is_dir():
        raise fail("is a directory, not a scenario file")
    try:
        return path.read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise fail(f"not a UTF-8 text file (byte {exc.start})") from None
    except OSError as exc:
        raise fail(f"cannot be read ({exc.strerror})") from None


def _duplicate_keys(node: yaml.Node | None, file: str, prefix: Loc = ()) -> list[Problem]:
    """PyYAML keeps the last of repeated keys silently; a repeated key is almost always a typo."""
    out: list[Problem] = []
    if isinstance(node, yaml.MappingNode):
        seen = set()
        for key, value in node.value:
            k = key.value
            if k in seen:
                out.append(Problem(file, key.start_mark.line + 1, key.start_mark.column + 1,
                                   _format_loc((*prefix, k)), "key given twice"))
            seen.add(k)
            out += _duplicate_keys(value, file, (*prefix, k))
    elif isinstance(node, yaml.SequenceNode):
        for i, item in enumerate(node.value):
            out += _duplicate_keys(item, file, (*prefix, i))
    return out


def _walk(root: yaml.Node, loc: Loc) -> tuple[yaml.Node, yaml.Node | None]:
    """The deepest node along ``loc`` and the key node naming it."""
    node, key_node = root, None
    for part in loc:
        if isinstance(node, yaml.MappingNode):
            match = next(((k, v) for k, v in node.value if k.value == str(part)), None)
            if match is None:
                break
            key_node, node = match
        elif isinstance(node, yaml.SequenceNode) and isinstance(part, int) and \
                0 <= part < len(node.value):
            key_node, node = None, node.value[part]
        else:
            break
    return node, key_node


def _strip_tags(loc: Loc) -> Loc:
    """Drop the tag pydantic puts after a tagged union's field; it names no YAML node."""
    out: list[str | int] = []
    skip = False
    for part in loc:
        if not skip:
            out.append(part)
        skip = not skip and part in UNION_FIELDS
    return tuple(out)


def _located(root: yaml.Node, file: str, loc: Loc, message: str,
             at_key: bool = False) -> Problem:
    node, key_node = _walk(root, loc)
    mark = (key_node if at_key and key_node is not None else node).start_mark
    return Problem(file, mark.line + 1, mark.column + 1, _format_loc(loc), message)


def _format_loc(loc: Loc) -> str:
    text = ""
    for part in loc:
        text += f"[{part}]" if isinstance(part, int) else (f".{part}" if text else str(part))
    return text


def _without_typo_twins(errors: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """A misspelt key yields 'unknown field' and 'missing'; keep only the first, with its hint."""
    extras = {(tuple(e["loc"][:-1]), str(e["loc"][-1])) for e in errors
              if e["type"] == "extra_forbidden"}
    def is_twin(e):
        if e["type"] != "missing":
            return False
        parent, name = tuple(e["loc"][:-1]), str(e["loc"][-1])
        return any(p == parent and difflib.get_close_matches(k, [name], n=1)
                   for p, k in extras)
    return [e for e in errors if not is_twin(e)]


def _problem_from_pydantic(err: dict[str, Any], root: yaml.Node, file: str) -> Problem:
    raw_loc = tuple(err["loc"])
    loc = _strip_tags(raw_loc)
    kind = err["type"]
    got = err.get("input")
    if kind == "missing":
        message = "required field is missing"
    elif kind == "extra_forbidden":
        allowed = _allowed_fields(raw_loc[:-1])
        hint = difflib.get_close_matches(str(loc[-1]), allowed, n=1)
        message = "unknown field" + (f" (did you mean {hint[0]!r}?)" if hint else
                                     f" (allowed: {', '.join(allowed)})" if allowed else "")
        return _located(root, file, loc, message, at_key=True)
    elif kind == "value_error":
        message = str(err["msg"]).removeprefix("Value error, ")
    elif kind in ("float_parsing", "float_type", "int_parsing", "int_type", "int_from_float"):
        wanted = "a whole number" if kind.startswith("int") else "a number"
        message = f"must be {wanted} (got {_show(got)})"
    elif kind in ("union_tag_not_found", "union_tag_invalid"):
        tag = got.get("model") if isinstance(got, dict) else None
        message = (f"unknown model {tag!r} (expected 'peaks' or 'table')" if tag is not None
                   else "must be a mapping with model: peaks or model: table")
    elif kind in ("dict_type", "model_type", "model_attributes_type"):
        message = f"must be a mapping of fields (got {_show(got)})"
    elif kind == "list_type":
        message = f"must be a list (got {_show(got)})"
    elif kind == "string_pattern_mismatch":
        message = f"may contain only letters, digits, '_', '.' and '-' (got {_show(got)})"
    elif kind in ("too_short", "too_long") and isinstance(got, (list, tuple)):
        message = f"{err['msg'][0].lower()}{err['msg'][1:]}"
    elif kind == "finite_number":
        message = f"must be a finite number (got {_show(got)})"
    else:
        message = f"{err['msg'][0].lower()}{err['msg'][1:]} (got {_show(got)})"
    return _located(root, file, loc, message)


def _show(value: Any) -> str:
    text = repr(value) if isinstance(value, str) else str(value)
    return text if len(text) <= 40 else text[:37] + "..."


def _allowed_fields(loc: Loc) -> list[str]:
    """Field names of the model at ``loc`` (best effort, for typo hints)."""
    model: Any = Scenario
    for part in loc:
        if isinstance(part, int):
            continue
        fields = getattr(model, "model_fields", {})
        if part not in fields:
            variants = [m for m in _union_members(model) if m.model_fields.get("model")
                        and m.model_fields["model"].default == part]
            if variants:
                model = variants[0]
                continue
            return []
        model = _model_of(fields[part].annotation)
        if model is None:
            return []
    return sorted(getattr(model, "model_fields", {}))


def _union_members(annotation: Any) -> list[type[BaseModel]]:
    args = getattr(annotation, "__args__", ())
    out = []
    for a in args:
        out += _union_members(a) if getattr(a, "__args__", None) else (
            [a] if isinstance(a, type) and issubclass(a, BaseModel) else [])
    return out


def _model_of(annotation: Any) -> Any:
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return annotation
    members = _union_members(annotation)
    return annotation if not members else (members[0] if len(members) == 1 else annotation)


def _load_rcs_table(spec: TableRcsSpec, base_dir: Path) -> list[tuple[Loc, str]]:
    """Read the RCS table beside the scenario; problems point at ``uav.rcs.file``."""
    loc: Loc = ("uav", "rcs", "file")
    path = (base_dir / spec.file)
    if not path.is_file():
        return [(loc, f"RCS table {spec.file!r} not found" if not path.exists()
                 else f"RCS table {spec.file!r} is not a file")]
    azimuths, values = [], []
    try:
        with path.open(newline="", encoding="utf-8") as fh:
            rows = list(csv.reader(fh))
    except (OSError, UnicodeDecodeError) as exc:
        return [(loc, f"RCS table {spec.file!r} cannot be read ({exc})")]
    header = [c.strip() for c in rows[0]] if rows else []
    if header != ["azimuth_deg", "rcs_dbsm"]:
        return [(loc, f"{spec.file}:1: header must be 'azimuth_deg,rcs_dbsm' (got "
                      f"{','.join(header) or 'nothing'!r})")]
    for n, row in enumerate(rows[1:], start=2):
        if not row or all(not c.strip() for c in row):
            continue
        if len(row) != 2:
            return [(loc, f"{spec.file}:{n}: expected 2 columns, got {len(row)}")]
        try:
            az, val = float(row[0]), float(row[1])
        except ValueError:
            return [(loc, f"{spec.file}:{n}: not a number ({','.join(row)!r})")]
        if not (math.isfinite(az) and math.isfinite(val)):
            return [(loc, f"{spec.file}:{n}: values must be finite")]
        if azimuths and az <= azimuths[-1]:
            return [(loc, f"{spec.file}:{n}: azimuth_deg must increase "
                          f"({az:g} after {azimuths[-1]:g})")]
        azimuths.append(az)
        values.append(val)
    if len(azimuths) < 4:
        return [(loc, f"{spec.file}: needs at least 4 rows (got {len(azimuths)})")]
    if azimuths[0] != 0.0 or azimuths[-1] != 360.0:
        return [(loc, f"{spec.file}: azimuth_deg must run from 0 to 360 "
                      f"(got {azimuths[0]:g} to {azimuths[-1]:g})")]
    if abs(values[0] - values[-1]) > 1e-9:
        return [(loc, f"{spec.file}: rcs_dbsm at 360 deg must equal the value at 0 deg "
                      f"({values[-1]:g} vs {values[0]:g}); the pattern is periodic")]
    spec._azimuth_deg, spec._rcs_dbsm = azimuths, values
    return []
