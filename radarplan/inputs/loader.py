"""Read a scenario file, reporting every problem as ``file:line:col: field: message``.

Line numbers come from walking ``yaml.compose`` along each error's location, so a
message points at the offending value (or at the mapping that lacks a key).
"""

from __future__ import annotations

import csv
import difflib
import io
import math
import reprlib
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml
from pydantic import BaseModel, ValidationError

from radarplan.common.files import FileProblem, inside, read_bytes, sha256_hex
from radarplan.common.text import literal
from radarplan.inputs.dem_file import MAX_DEM_BYTES, DemProblem, parse_dem, read_dem_bytes
from radarplan.inputs.scenario import (
    DBSM_MAX,
    DBSM_MIN,
    MAX_RADARS,
    UNION_FIELDS,
    Loc,
    Scenario,
    TableRcsSpec,
    cross_checks,
    route_locs,
)
from radarplan.inputs.yaml_reader import MERGE_TAG, YamlProblem, compose, non_text_keys, read_limited


@dataclass(frozen=True)
class Problem:
    file: str
    line: int | None
    column: int | None
    field: str
    message: str

    def __str__(self) -> str:
        where = self.file if self.line is None else f"{self.file}:{self.line}" + (
            "" if self.column is None else f":{self.column}")
        text = f"{where}: {self.field}: {self.message}" if self.field else f"{where}: {self.message}"
        return literal(text)


class ScenarioError(Exception):
    """Raised with every problem found in a scenario file."""

    def __init__(self, problems: list[Problem]):
        self.problems = problems
        super().__init__("\n".join(str(p) for p in problems))


def load_scenario(path: str | Path, overrides: list[str] | None = None,
                  prune_sites: Callable[[Scenario, int], int] | None = None) -> Scenario:
    """Read and validate a scenario; ``overrides`` are ``key.path=value`` strings
    (list items by index, values in YAML syntax) applied before validation.

    ``prune_sites(scenario, first)`` drops the radars read from site files (from index
    ``first`` on) that cannot reach the route, and says how many it dropped: judging
    that takes the physics, which the front ends hand in (radarplan.physics.reach).
    Without it every site is kept."""
    path = Path(path)
    try:
        text = read_limited(path)
    except YamlProblem as exc:
        raise ScenarioError([Problem(str(path), exc.line, exc.column, "", exc.message)]) from None
    return scenario_from_text(text, str(path), path.parent, overrides, prune_sites)


def scenario_from_text(text, file: str = "<scenario>", base_dir: Path | None = None,
                       overrides: list[str] | None = None,
                       prune_sites: Callable[[Scenario, int], int] | None = None) -> Scenario:
    """As ``load_scenario``, from YAML text; problems are located in ``file``.  Without
    ``base_dir`` (text not read from a folder) a scenario may name no files."""
    early: list[Problem] = []
    try:
        data, root = compose(text,
                             inspect=lambda root: early.extend(key_problems(root, file)))
    except YamlProblem as exc:
        raise ScenarioError(early + [Problem(file, exc.line, exc.column, "",
                                             exc.message)]) from None
    if early:
        raise ScenarioError(early)
    if data is None:
        raise ScenarioError([Problem(file, None, None, "", "file is empty")])
    if not isinstance(data, dict):
        raise ScenarioError([Problem(file, 1, 1, "", "the top level must be a mapping "
                                     f"of fields (got a {type(data).__name__})")])
    where = _Locator(root, file)
    for item in overrides or ():
        where.overrides.append(_apply_override(data, item, file))
    try:
        scenario = Scenario.model_validate(data)
    except ValidationError as exc:
        raise ScenarioError([_problem_from_pydantic(err, where)
                             for err in _without_typo_twins(exc.errors())]) from None
    except RecursionError:
        raise ScenarioError([Problem(file, None, None, "", "nested too deeply")]) from None
    inline = len(scenario.radars)
    named = _named_files(scenario)
    if base_dir is None and named:
        raise ScenarioError([where.problem(loc, "a scenario given as text or a mapping "
                                           "names no files: write it to a file beside them")
                             for loc in named])
    if scenario.radar_files:
        sites = _load_radar_files(scenario, base_dir, where)
        if sites:
            raise ScenarioError(sites)
    issues = cross_checks(scenario)
    if isinstance(scenario.uav.rcs, TableRcsSpec) and not issues:
        issues += _load_rcs_table(scenario.uav.rcs, base_dir)
    if scenario.world.terrain is not None and not issues:
        issues += _load_terrain(scenario, base_dir)
    if issues:
        raise ScenarioError([where.problem(loc, msg) for loc, msg in issues])
    if len(scenario.radars) > inline:
        _prune_sites(scenario, inline, where, prune_sites)
    for radar in [*scenario.radars, *scenario.threats]:
        if radar.altitude_m is None:   # no terrain: sites at sea level
            radar.altitude_m = 0.0
    return scenario


def _named_files(scenario: Scenario) -> list[Loc]:
    """Where the scenario names a file of its own (site files, RCS table, terrain)."""
    named: list[Loc] = [("radar_files", k) for k in range(len(scenario.radar_files))]
    if isinstance(scenario.uav.rcs, TableRcsSpec) and scenario.uav.rcs.file is not None:
        named.append(("uav", "rcs", "file"))
    if scenario.world.terrain is not None:
        named.append(("world", "terrain", "file"))
    return named


class _Locator:
    """Where a field's value came from: its node in the file, or a --set argument."""

    def __init__(self, root: yaml.Node, file: str):
        self.root, self.file = root, file
        self.overrides: list[tuple[Loc, str]] = []
        self.sites: dict[int, tuple[str, int | None]] = {}   # radars read from files

    def problem(self, loc: Loc, message: str, at_key: bool = False) -> Problem:
        if len(loc) >= 2 and loc[0] == "radars" and loc[1] in self.sites:
            name, line = self.sites[loc[1]]
            return Problem(name, line, None, _format_loc(loc[2:]), message)
        for path, item in self.overrides:
            if tuple(str(p) for p in loc[:len(path)]) == path:
                return Problem(f"{self.file}: --set {item}", None, None, _format_loc(loc),
                               message)
        node, key_node, alias = _walk(self.root, loc)
        mark = (key_node if at_key and key_node is not None else node).start_mark
        if alias is not None and alias is not node:
            message += f" (in the anchor on line {mark.line + 1})"
            mark = alias.start_mark
        return Problem(self.file, mark.line + 1, mark.column + 1, _format_loc(loc), message)


def _apply_override(data: dict, item: str, file: str) -> tuple[Loc, str]:
    """Apply one ``key.path=value``; returns the path it set and the argument."""
    key, sep, raw = item.partition("=")
    parts = [p for p in key.strip().split(".") if p]

    def fail(message: str) -> ScenarioError:
        return ScenarioError([Problem(f"{file}: --set {item}", None, None, "", message)])

    if not sep or not parts:
        raise fail("needs key.path=value")
    try:
        value, _ = compose(raw)
    except YamlProblem as exc:
        raise fail(f"the value is not valid YAML ({exc.message})") from None
    node = data
    for i, part in enumerate(parts):
        last = i == len(parts) - 1
        if isinstance(node, list):
            if not part.isdigit() or int(part) >= len(node):
                raise fail(f"no item {part!r} in a list of {len(node)}")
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
            raise fail(f"{'.'.join(parts[:i])} is not a mapping or list")
    return tuple(parts), item


def key_problems(root: yaml.Node, file: str) -> list[Problem]:
    """Keys that are not text, and keys given twice, in the tree as written."""
    out = [Problem(file, k.start_mark.line + 1, k.start_mark.column + 1, "",
                   f"field names must be text (got {_show(k.value)})")
           for k in non_text_keys(root)]
    return out + _duplicate_keys(root, file)


def _duplicate_keys(root: yaml.Node, file: str) -> list[Problem]:
    """PyYAML keeps the last of repeated keys silently; a repeated key is almost always a
    typo.  Each mapping is walked once, however many aliases share it."""
    out: list[Problem] = []
    seen_nodes: set[int] = set()
    stack: list[tuple[yaml.Node, Loc]] = [(root, ())]
    while stack:
        node, prefix = stack.pop()
        if isinstance(node, yaml.ScalarNode) or id(node.value) in seen_nodes:
            continue
        seen_nodes.add(id(node.value))
        if isinstance(node, yaml.MappingNode):
            keys = set()
            for key, value in node.value:
                k = key.value
                if key.tag == MERGE_TAG:   # ``<<: *base``: its keys may be overridden
                    stack.append((value, prefix))
                    continue
                if not isinstance(key, yaml.ScalarNode):
                    continue   # reported as a key that is not text
                if k in keys:
                    out.append(Problem(file, key.start_mark.line + 1, key.start_mark.column + 1,
                                       _format_loc((*prefix, k)), "key given twice"))
                keys.add(k)
                stack.append((value, (*prefix, k)))
        else:
            stack.extend((item, (*prefix, i)) for i, item in enumerate(node.value))
    return sorted(out, key=lambda p: (p.line, p.column))


def _walk(root: yaml.Node, loc: Loc) -> tuple[yaml.Node, yaml.Node | None, yaml.Node | None]:
    """The deepest node along ``loc``, the key node naming it, and the last alias on the
    way above it (whose anchor's lines the node's own mark points into)."""
    node, key_node, alias = root, None, None
    for part in loc:
        if getattr(node, "anchor_mark", None) is not None:
            alias = node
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
    return node, key_node, alias


def _strip_tags(loc: Loc) -> Loc:
    """Drop the tag pydantic puts after a tagged union's field; it names no YAML node."""
    out: list[str | int] = []
    skip = False
    for part in loc:
        if not skip:
            out.append(part)
        skip = not skip and part in UNION_FIELDS
    return tuple(out)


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


def _problem_from_pydantic(err: dict[str, Any], where: _Locator,
                           model: type[BaseModel] = Scenario) -> Problem:
    raw_loc = tuple(err["loc"])
    loc = _strip_tags(raw_loc)
    kind = err["type"]
    got = err.get("input")
    if kind == "missing":
        message = "required field is missing"
    elif kind == "extra_forbidden":
        allowed = _allowed_fields(raw_loc[:-1], model)
        hint = difflib.get_close_matches(str(loc[-1]), allowed, n=1)
        message = "unknown field" + (f" (did you mean {hint[0]!r}?)" if hint else
                                     f" (allowed: {', '.join(allowed)})" if allowed else "")
        return where.problem(loc, message, at_key=True)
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
    return where.problem(loc, message)


_SHORT = reprlib.Repr()  # keyword arguments only from Python 3.12
_SHORT.maxlevel, _SHORT.maxlist, _SHORT.maxdict = 2, 4, 4
_SHORT.maxstring = _SHORT.maxother = 40


def _show(value: Any) -> str:
    """A short form of a user's value (never the whole of a large or shared structure)."""
    text = _SHORT.repr(value) if not isinstance(value, (int, float)) else str(value)
    return text if len(text) <= 40 else text[:37] + "..."


def _allowed_fields(loc: Loc, model: Any = Scenario) -> list[str]:
    """Field names of the model at ``loc`` (best effort, for typo hints)."""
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


MAX_TABLE_BYTES = 4 << 20
MAX_TABLE_ROWS = 100_000


def confined_file(base_dir: Path, name: str, max_bytes: int = MAX_TABLE_BYTES) -> Path | str:
    """The file ``name`` inside ``base_dir`` (links resolved first), or why not: data files
    a scenario names must lie in the scenario's folder or below it."""
    try:
        path = inside(base_dir, name)
    except FileProblem:
        return f"{name!r} is outside the scenario's folder; data files must lie in it or below"
    if not path.exists():
        return f"{name!r} not found"
    if not path.is_file():
        return f"{name!r} is not a regular file"
    if path.stat().st_size > max_bytes:
        return f"{name!r} is too large (more than {max_bytes} bytes)"
    return path


def _load_rcs_table(spec: TableRcsSpec, base_dir: Path) -> list[tuple[Loc, str]]:
    """Read the RCS table (beside the scenario, or inline); problems point at its field.

    A file that is not a valid table is never quoted: only its name and line number are.
    """
    if spec.file is None:
        rows = [(k, [a, v]) for k, (a, v) in
                enumerate(zip(spec.azimuth_deg, spec.rcs_dbsm, strict=True), start=1)]
        return _check_table(spec, ("uav", "rcs", "rcs_dbsm"), "row", rows)
    loc: Loc = ("uav", "rcs", "file")
    path = confined_file(base_dir, spec.file)
    if isinstance(path, str):
        return [(loc, f"RCS table {path}")]
    name = spec.file
    rows: list[list[str]] = []
    try:
        data = read_bytes(path, MAX_TABLE_BYTES, name)
        for row in csv.reader(io.StringIO(data.decode("utf-8-sig"), newline="")):
            rows.append(row)
            if len(rows) > MAX_TABLE_ROWS + 1:
                return [(loc, f"{name}: more than {MAX_TABLE_ROWS} rows")]
    except FileProblem as exc:
        return [(loc, str(exc))]
    except UnicodeDecodeError:
        return [(loc, f"{name}: not a UTF-8 text file")]
    except csv.Error as exc:
        return [(loc, f"{name}:{len(rows) + 1}: not a readable CSV row ({exc})")]
    header = [c.strip() for c in rows[0]] if rows else []
    if header != ["azimuth_deg", "rcs_dbsm"]:
        return [(loc, f"{name}:1: the header must be 'azimuth_deg,rcs_dbsm'")]
    body = [(n, row) for n, row in enumerate(rows[1:], start=2)
            if row and any(c.strip() for c in row)]
    problems = _check_table(spec, loc, name, body)
    if not problems:
        spec.attach(*spec.table, sha256=sha256_hex(data))   # the bytes read, not re-read
    return problems


def _check_table(spec: TableRcsSpec, loc: Loc, name: str, rows: list[tuple[int, list]]
                 ) -> list[tuple[Loc, str]]:
    """Rows (line number, [azimuth, value]) of a periodic table from 0 to 360 deg."""
    azimuths, values = [], []
    for n, row in rows:
        if len(row) != 2:
            return [(loc, f"{name}:{n}: expected 2 columns, got {len(row)}")]
        try:
            az, val = float(row[0]), float(row[1])
        except ValueError:
            return [(loc, f"{name}:{n}: not a number")]
        if not (math.isfinite(az) and math.isfinite(val)):
            return [(loc, f"{name}:{n}: values must be finite")]
        if not DBSM_MIN <= val <= DBSM_MAX:
            return [(loc, f"{name}:{n}: rcs_dbsm must lie within {DBSM_MIN:g}..{DBSM_MAX:g}")]
        if azimuths and az <= azimuths[-1]:
            return [(loc, f"{name}:{n}: azimuth_deg must increase "
                          f"({az:g} after {azimuths[-1]:g})")]
        azimuths.append(az)
        values.append(val)
    if len(azimuths) < 4:
        return [(loc, f"{name}: needs at least 4 rows (got {len(azimuths)})")]
    if azimuths[0] != 0.0 or azimuths[-1] != 360.0:
        return [(loc, f"{name}: azimuth_deg must run from 0 to 360 "
                      f"(got {azimuths[0]:g} to {azimuths[-1]:g})")]
    if abs(values[0] - values[-1]) > 1e-9:
        return [(loc, f"{name}: rcs_dbsm at 360 deg must equal the value at 0 deg "
                      f"({values[-1]:g} vs {values[0]:g}); the pattern is periodic")]
    spec.attach(azimuths, values)
    return []


def _load_terrain(scenario: Scenario, base_dir: Path) -> list[tuple[Loc, str]]:
    """Read the DEM; check it covers the route and radar sites; put sites on the ground."""
    spec = scenario.world.terrain
    loc: Loc = ("world", "terrain", "file")
    path = confined_file(base_dir, spec.file, MAX_DEM_BYTES)
    if isinstance(path, str):
        return [(loc, f"DEM {path}")]
    frame = scenario.origin.frame() if scenario.origin is not None else None
    try:
        data = read_dem_bytes(path, spec.file)
        dem = parse_dem(data, path.suffix, spec.file, frame)
    except DemProblem as exc:
        return [(loc, str(exc))]
    out = []
    for where, point in route_locs(scenario):
        x, y = point.x_km * 1e3, point.y_km * 1e3
        if not dem.contains(x, y, margin_m=dem.step_m):
            out.append((loc, f"{spec.file}: does not cover route point {point.name!r} "
                             f"({point.x_km:g}, {point.y_km:g}) km"))
            continue
        floor = float(dem.ground(x, y)) + scenario.uav.min_agl_m
        if point.altitude_m is not None and point.altitude_m < floor:
            out.append(((*where, "altitude_m"),
                        f"{point.altitude_m:g} m is below the ground plus min_agl_m there "
                        f"({floor:.0f} m, from {spec.file})"))
    for radar in [*scenario.radars, *scenario.threats]:
        if radar.altitude_m is None:
            inside = dem.contains(radar.x_km * 1e3, radar.y_km * 1e3)
            radar.altitude_m = float(dem.ground(radar.x_km * 1e3, radar.y_km * 1e3)) \
                if inside else 0.0
    if not out:
        spec.attach(dem, sha256_hex(data))
    return out


def _load_radar_files(scenario: Scenario, base_dir: Path, where: _Locator) -> list[Problem]:
    """Append the radars of every ``radar_files`` entry; problems name file and row."""
    from radarplan.inputs.radar_sites import MAX_SITE_FILE_BYTES, SiteProblem, read_sites

    problems = []
    for i, entry in enumerate(scenario.radar_files):
        loc: Loc = ("radar_files", i, "file")
        path = confined_file(base_dir, entry.file, MAX_SITE_FILE_BYTES)
        if isinstance(path, str):
            problems.append(where.problem(loc, f"radar sites {path}"))
            continue
        try:
            sites = read_sites(path, entry.file, entry.defaults.model_dump(exclude_none=True))
        except SiteProblem as exc:
            if exc.feature:
                problems.append(Problem(entry.file, None, None, exc.field,
                                        f"feature {exc.line}: {exc.message}"))
            else:
                problems.append(Problem(entry.file, exc.line, None, exc.field, exc.message))
            continue
        for line, radar in sites:
            where.sites[len(scenario.radars)] = (entry.file, line)
            scenario.radars.append(radar)
    return problems


def _prune_sites(scenario: Scenario, first: int, where: _Locator, prune_sites) -> None:
    """Keep the file-read sites that can reach where the aircraft may fly; say how many."""
    read = len(scenario.radars) - first
    if prune_sites is None:
        scenario.notes.append(f"radar_files: {read} sites read, none pruned")
    else:
        dropped = prune_sites(scenario, first)
        scenario.notes.append(f"radar_files: kept {read - dropped} of {read} sites; the "
                              f"other {dropped} cannot reach the area the route may use "
                              "(range at the loudest aspect, and the horizon)")
    if len(scenario.radars) > MAX_RADARS:
        within = "radars" if prune_sites is None else "radars within reach of the route"
        raise ScenarioError([where.problem(("radar_files",), f"{len(scenario.radars)} "
                                           f"{within}; at most {MAX_RADARS}")])


MAX_THREAT_BYTES = 64 << 10


def load_threat(text: str, label: str, appears_at_s: float):
    """One threat given on the command line: a YAML mapping written inline, or the name
    of a YAML file holding one; validated as a scenario's threat would be, appearing at
    ``appears_at_s`` unless it says otherwise.  ScenarioError names ``label``."""
    from radarplan.common.files import FileProblem, read_text

    stripped = text.strip()
    inline = stripped.startswith(("{", "[")) or "\n" in stripped or ": " in stripped
    file = label if inline else f"{label} ({text})"
    if not inline:
        try:
            stripped = read_text(Path(text), MAX_THREAT_BYTES, file)
        except FileProblem as exc:
            raise ScenarioError([Problem(file, None, None, "", exc.message)]) from None
    try:
        return _threat_spec(stripped, file, appears_at_s)
    except ScenarioError as exc:
        if "\n" in stripped:
            raise
        # Written on one line of the command line: a line and column say nothing more.
        raise ScenarioError([Problem(p.file, None, None, p.field, p.message)
                             for p in exc.problems]) from None


def _threat_spec(text: str, file: str, appears_at_s: float):
    from radarplan.inputs.scenario import ThreatSpec

    early: list[Problem] = []
    try:
        data, root = compose(text, inspect=lambda r: early.extend(key_problems(r, file)))
    except YamlProblem as exc:
        raise ScenarioError(early + [Problem(file, exc.line, exc.column, "",
                                             exc.message)]) from None
    if early:
        raise ScenarioError(early)
    if not isinstance(data, dict):
        raise ScenarioError([Problem(file, None, None, "", "give a mapping of the threat's "
                                     "fields (a radar's, and appears_at_s)")])
    data.setdefault("appears_at_s", appears_at_s)
    where = _Locator(root, file)
    try:
        return ThreatSpec.model_validate(data)
    except ValidationError as exc:
        raise ScenarioError([_problem_from_pydantic(err, where, ThreatSpec)
                             for err in _without_typo_twins(exc.errors())]) from None
