"""A hostile corpus: YAML attacks, schema edge cases, paths, encodings and sizes.

Each case is a file written into a fresh folder and validated as a user would; every one
must end with the documented exit code, one well-formed line per problem, no traceback, no
raw control character, nothing of a foreign file quoted, and (where it is an error) the
fragment that names the cause.  A SIGALRM guard turns a hang into a failure.
"""

import os

import pytest
from conftest import SCENARIOS, SECRET, handled, place, within_s
from typer.testing import CliRunner

from radarplan.app.cli import app

runner = CliRunner()
BASE = (SCENARIOS / "paper_scenario1.yaml").read_text()
MINIMAL = """name: tiny
radars:
  - {name: R1, x_km: 0, y_km: 40, detection: {range_km: 35.82, rcs_dbsm: -20, pd: 0.2}}
route:
  start: {name: A, x_km: -90, y_km: 0, altitude_m: 1000}
  end: {name: B, x_km: 90, y_km: 0}
"""
TABLE = MINIMAL + "uav:\n  rcs: {model: table, file: %s}\n"
GOOD_TABLE = "azimuth_deg,rcs_dbsm\n0,-25\n90,-15\n180,-10\n270,-15\n360,-25\n"


def edit(old, new, text=BASE):
    assert old in text, old
    return text.replace(old, new, 1)


def laughs(levels=9, width=9):
    lines = ["name: bomb", 'a0: &a0 ["lol"]']
    for k in range(1, levels):
        lines.append(f"a{k}: &a{k} [" + ", ".join([f"*a{k - 1}"] * width) + "]")
    lines.append(f"route: {{start: *a{levels - 1}}}")
    return "\n".join(lines) + "\n"


def nested(depth, opener="[", closer="]"):
    return "name: deep\ndescription: " + opener * depth + closer * depth + "\n"


def radars(n):
    rows = "".join(f"  - {{name: R{k}, x_km: {k}, y_km: 50, detection: {{range_km: 10, "
                   f"rcs_dbsm: -20, pd: 0.2}}}}\n" for k in range(n))
    return MINIMAL.replace("radars:\n  - {name: R1, x_km: 0, y_km: 40, detection: {range_km: "
                           "35.82, rcs_dbsm: -20, pd: 0.2}}\n", "radars:\n" + rows)


def alias_chain(links=8, depth=12):
    lines = ["name: chain", "c0: &c0 " + "[" * depth + "1" + "]" * depth]
    for k in range(1, links):
        lines.append(f"c{k}: &c{k} " + "[" * depth + f"*c{k - 1}" + "]" * depth)
    lines.append(f"description: *c{links - 1}")
    return "\n".join(lines) + "\n"


# name: (scenario text or bytes, extra files {name: text|bytes|("link", target)|"dir"},
#        --set arguments, exit code, fragment expected in the output)
CASES = {
    # YAML-level attacks
    "billion_laughs": (laughs(), {}, [], 2, "too large once aliases are expanded"),
    "many_aliases": ("name: x\na: &a 1\nb: [" + ", ".join(["*a"] * 1200) + "]\n", {}, [], 2,
                     "too many aliases"),
    "recursive_anchor": ("name: x\nroute: &r {start: *r}\n", {}, [], 2, "recursive anchor"),
    "empty_tagged_float": ("name: x\n0: !!float \n", {}, [], 2, ":2:4: the value cannot be "
                           "read as float"),
    "recursive_list": ("name: x\nradars: &l [*l]\n", {}, [], 2, "recursive anchor"),
    "deep_list": (nested(500), {}, [], 2, "nested deeper than"),
    "deep_mapping": ("name: x\ndescription: " + "{a: " * 300 + "1" + "}" * 300 + "\n", {}, [],
                     2, "nested deeper than"),
    "deep_block_mapping": ("name: x\n" + "".join("  " * k + f"k{k}:\n" for k in range(120))
                           + "  " * 120 + "v: 1\n", {}, [], 2, "nested deeper than"),
    "alias_chain_depth": (alias_chain(), {}, [], 2, "once aliases are expanded"),
    "long_integer": (edit("x_km: -90", "x_km: -9" + "0" * 5000), {}, [], 2, "digits is too long"),
    "huge_float": (edit("x_km: -90", "x_km: 1.0e400"), {}, [], 2, "finite"),
    "nan_value": (edit("x_km: -90", "x_km: .nan"), {}, [], 2, "finite"),
    "python_tag": (edit("name: paper-scenario-1", "name: !!python/object/apply:os.system "
                        "['echo pwned']"), {}, [], 2, "YAML syntax error"),
    "custom_tag": (edit("x_km: -90", "x_km: !km 90"), {}, [], 2, "YAML syntax error"),
    "binary_tag": (edit("x_km: -90", "x_km: !!binary aGVsbG8="), {}, [], 2, "must be a number"),
    "timestamp": (edit("x_km: -90", "x_km: 2001-12-14"), {}, [], 2, "must be a number"),
    "set_tag": (edit("radars:\n", "radars: !!set {a, b}\nold_radars:\n"), {}, [], 2, ""),
    "duplicate_key": (edit("  t_loss_s: 60", "  t_loss_s: 60\n  t_loss_s: 70"), {}, [], 2,
                      "key given twice"),
    "int_key": (MINIMAL + "1: one\n", {}, [], 2, "field names must be text"),
    "bool_key": (MINIMAL + "yes: 1\n", {}, [], 2, "field names must be text"),
    "null_key": (MINIMAL + "~: 1\n", {}, [], 2, "field names must be text"),
    "list_key": (MINIMAL + "? [a, b]\n: 1\n", {}, [], 2, "field names must be text"),
    "two_documents": (MINIMAL + "---\nname: other\n", {}, [], 2, "YAML syntax error"),
    "empty": ("", {}, [], 2, "file is empty"),
    "only_comment": ("# nothing here\n", {}, [], 2, "file is empty"),
    "top_list": ("- a\n- b\n", {}, [], 2, "must be a mapping"),
    "top_scalar": ("hello\n", {}, [], 2, "must be a mapping"),
    "tab_indent": ("name: x\nroute:\n\tstart: 1\n", {}, [], 2, "YAML syntax error"),
    "unclosed_flow": ("name: x\nroute: {start: [1,\n", {}, [], 2, "YAML syntax error"),
    # Encodings
    "utf16": (MINIMAL.encode("utf-16"), {}, [], 2, "not a UTF-8"),
    "latin1": (MINIMAL.replace("tiny", "caf\xe9").encode("latin-1"), {}, [], 2, "not a UTF-8"),
    "nul_byte": (MINIMAL.encode() + b"description: a\x00b\n", {}, [], 2, "YAML syntax error"),
    "utf8_bom": (b"\xef\xbb\xbf" + MINIMAL.encode(), {}, [], 0, "scenario is valid"),
    "escape_in_description": (MINIMAL + 'description: "\\e[2J\\e[31mred"\n', {}, [], 2,
                              "control characters"),
    "bidi_in_band": (MINIMAL.replace("{name: R1,", '{name: R1, band: "X\\u202e",'), {}, [], 2,
                     "control characters"),
    # Schema edge cases
    "bool_as_number": (edit("x_km: -90", "x_km: yes"), {}, [], 2, "must be a number (got True)"),
    "bool_iterations": (MINIMAL + "solver: {max_iterations: true}\n", {}, [], 2,
                        "whole number"),
    "iterations_wrap": (MINIMAL + "solver: {max_iterations: 2147483648}\n", {}, [], 2,
                        "2147483647"),
    "quoted_number": (edit("x_km: -90", 'x_km: "-90"'), {}, [], 2, "must be a number"),
    "no_exposure_time": (MINIMAL + "game: {t_search_s: 0, t_resp_s: 0}\n", {}, [], 2,
                         "at least 0.5"),
    "position_far": (edit("x_km: -90", "x_km: -1.0e9"), {}, [], 2, "greater than or equal"),
    "altitude_space": (edit("altitude_m: 1000", "altitude_m: 1.0e12"), {}, [], 2,
                       "less than or equal"),
    "radar_named_network": (MINIMAL.replace("name: R1", "name: network"), {}, [], 2,
                            "reserved"),
    "too_many_radars": (radars(201), {}, [], 2, "at most 200"),
    "markup_description": (MINIMAL + 'description: "[/x] [bold]bold[/bold] :smile:"\n', {}, [],
                           0, "[/x] [bold]bold[/bold] :smile:"),
    "mathtext_band": (MINIMAL.replace("{name: R1,", "{name: R1, band: '$\\x$',"), {}, [], 0,
                      "scenario is valid"),
    "negative_speed": (MINIMAL + "uav: {speed_min_mps: -5}\n", {}, [], 2, "greater than 0"),
    "route_as_list": ("name: x\nroute: [1, 2]\n", {}, [], 2, "must be a mapping"),
    "radars_as_text": (MINIMAL.replace("radars:\n  - {name: R1, x_km: 0, y_km: 40, detection: "
                                       "{range_km: 35.82, rcs_dbsm: -20, pd: 0.2}}\n",
                                       "radars: R1\n"), {}, [], 2, "must be a list"),
    "unknown_term": (MINIMAL + "objective: {weights: {tyme: 1}}\n", {}, [], 2,
                     "did you mean 'time'"),
    "negative_weight": (MINIMAL + "objective: {weights: {time: -1}}\n", {}, [], 2,
                        "0 or greater"),
    "all_zero_weights": (MINIMAL + "objective: {weights: {time: 0}}\n", {}, [], 2,
                         "at least one weight"),
    "long_name": (MINIMAL.replace("name: tiny", "name: " + "x" * 100), {}, [], 2, "at most 64"),
    "name_with_spaces": (MINIMAL.replace("name: tiny", "name: my plan"), {}, [], 2,
                         "may contain only"),
    "too_many_peaks": (MINIMAL + "uav:\n  rcs:\n    peaks:\n" + "".join(
        f"      - {{azimuth_deg: {k}, rcs_dbsm: 0, width_deg: 1}}\n" for k in range(51)), {},
        [], 2, "at most 50"),
    # Paths: tables confined to the scenario's folder, foreign content never quoted
    "table_parent": (TABLE % "../outside.csv", {"../outside.csv": SECRET + "\n"}, [], 2,
                     "outside the scenario's folder"),
    "table_absolute": (TABLE % "/etc/passwd", {}, [], 2, "outside the scenario's folder"),
    "table_symlink": (TABLE % "link.csv", {"../outside.csv": SECRET + "\n",
                                           "link.csv": ("link", "../outside.csv")}, [], 2,
                      "outside the scenario's folder"),
    "table_directory": (TABLE % "sub", {"sub": "dir"}, [], 2, "not a regular file"),
    "table_binary": (TABLE % "rcs.csv", {"rcs.csv": bytes(range(256)) * 4}, [], 2,
                     "not a UTF-8"),
    "table_long_field": (TABLE % "rcs.csv", {"rcs.csv": "azimuth_deg,rcs_dbsm\n" + "9" * 200_000
                                             + ",1\n"}, [], 2, "not a readable CSV row"),
    "table_secret_header": (TABLE % "rcs.csv", {"rcs.csv": SECRET + "\n0,1\n"}, [], 2,
                            "header must be"),
    "table_value_range": (TABLE % "rcs.csv", {"rcs.csv": GOOD_TABLE.replace("-10", "500")}, [],
                          2, "within -100..100"),
    "table_good": (TABLE % "rcs.csv", {"rcs.csv": GOOD_TABLE}, [], 0, "scenario is valid"),
    "set_table_outside": (TABLE % "rcs.csv", {"rcs.csv": GOOD_TABLE,
                                              "../outside.csv": SECRET + "\n"},
                          ["uav.rcs.file=../outside.csv"], 2, "outside the scenario's folder"),
    # --set
    "set_names_itself": (MINIMAL, {}, ["game.p_low=2"], 2, "--set game.p_low=2: game.p_low"),
    "set_deep_value": (MINIMAL, {}, ["description=" + "[" * 1000 + "]" * 1000], 2,
                       "--set description="),
    "set_no_equals": (MINIMAL, {}, ["game.p_low"], 2, "needs key.path=value"),
    "set_bad_index": (MINIMAL, {}, ["radars.7.x_km=1"], 2, "no item '7'"),
    # Sizes
    "too_large_file": (MINIMAL + "#" + "x" * (1 << 20) + "\n", {}, [], 2, "too large"),
}


def _write_case(tmp_path, name, content, extra):
    folder = tmp_path / "case"
    folder.mkdir()
    place(folder, extra)
    path = folder / f"{name}.yaml"
    if isinstance(content, bytes):
        path.write_bytes(content)
    else:
        path.write_text(content)
    return path


def _validate(args):
    with within_s(30, "validation"):
        return runner.invoke(app, ["validate", *args])


def test_the_corpus_is_large_enough():
    assert len(CASES) >= 50


@pytest.mark.parametrize("name", sorted(CASES))
def test_hostile_case(tmp_path, name):
    content, extra, sets, code, fragment = CASES[name]
    path = _write_case(tmp_path, name, content, extra)
    args = [str(path), *(a for s in sets for a in ("--set", s))]
    handled(_validate(args), code, fragment, located=code == 2)


def test_alias_errors_point_at_the_alias(tmp_path):
    text = MINIMAL.replace("name: tiny\n", "name: tiny\nx_anchor: &bad {range_km: -1, "
                           "rcs_dbsm: -20, pd: 0.2}\n").replace(
        "radars:\n  - {name: R1, x_km: 0, y_km: 40, detection: {range_km: 35.82, rcs_dbsm: -20, "
        "pd: 0.2}}\n", "radars:\n  - name: R1\n    x_km: 0\n    y_km: 40\n    detection: *bad\n")
    path = _write_case(tmp_path, "alias", text, {})
    out = _validate([str(path)]).output
    alias_line = text.splitlines().index("    detection: *bad") + 1
    # Two problems: the anchor's stray top-level key, and the alias's bad range.
    assert f":{alias_line}:" in out and "radars[0].detection" in out, out


def test_a_special_file_is_refused_without_reading_it(tmp_path):
    if not os.path.exists("/dev/zero"):
        pytest.skip("no /dev/zero")
    result = _validate(["/dev/zero"])
    assert result.exit_code == 2 and "not a regular file" in result.output
