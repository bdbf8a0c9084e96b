"""Mutations of a scenario's YAML *text*: every outcome is a Scenario or one-line errors.

The mutations work on what a file can hold and the loaded data cannot: anchors and aliases,
tags, nesting, indentation, duplicate keys, type swaps, encodings and raw bytes.
"""

import re
import tempfile
from pathlib import Path

from conftest import SCENARIOS
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from radarplan.inputs.loader import ScenarioError, load_scenario

BASE = (SCENARIOS / "paper_scenario1.yaml").read_text()
LINES = BASE.splitlines()
VALUE_LINES = [i for i, ln in enumerate(LINES) if re.match(r"^\s*[\w-]+: \S", ln)
               and not ln.lstrip().startswith("#")]
FORMAT = re.compile(r"^[^\n]+?(:\d+:\d+)?: ([^:\n]+: )?.+$")
CONTROL = re.compile(r"[\x00-\x08\x0b-\x1f\x7f]")

REPLACEMENTS = ["yes", "no", "~", "[]", "{}", "[1, [2, [3]]]", '"12"', "1e999", "-.inf",
                "0x1F", "0o17", "1_000", "2001-12-14", "!!binary aGk=", "!!python/none ''",
                "!custom 1", "!!set {a}", "*missing", "&a 1", "|\n  text", ">-\n  folded",
                "'\u202e'", '"\\e[31m"', '"\\0"', "9" * 60, "{a: &b [*b]}"]


@st.composite
def mutated(draw):
    lines = list(LINES)
    for _ in range(draw(st.integers(1, 4))):
        op = draw(st.sampled_from(["value", "alias", "duplicate", "delete", "indent", "nest",
                                   "tag", "insert"]))
        i = draw(st.sampled_from(VALUE_LINES))
        if i >= len(lines):
            continue
        key, _, value = lines[i].partition(": ")
        if op == "value":
            lines[i] = f"{key}: {draw(st.sampled_from(REPLACEMENTS))}"
        elif op == "alias":
            j = draw(st.sampled_from(VALUE_LINES))
            if j < len(lines) and j != i:
                lines[i] = f"{key}: &anc{i} {value}"
                k2, _, _ = lines[j].partition(": ")
                lines[j] = f"{k2}: *anc{i}"
        elif op == "duplicate":
            lines.insert(i, lines[i])
        elif op == "delete":
            del lines[i]
        elif op == "indent":
            lines[i] = draw(st.sampled_from(["\t", " ", "   "])) + lines[i]
        elif op == "nest":
            depth = draw(st.integers(1, 80))
            lines[i] = f"{key}: " + "[" * depth + value + "]" * depth
        elif op == "tag":
            lines[i] = f"{key}: {draw(st.sampled_from(['!!str', '!!int', '!!float', '!!map', '!x']))} {value}"
        elif op == "insert":
            lines.insert(i, draw(st.text(max_size=30)))
    text = "\n".join(lines) + "\n"
    encoding = draw(st.sampled_from(["utf-8", "utf-8", "utf-8", "utf-16", "latin-1", "bytes"]))
    if encoding == "bytes":
        data = text.encode("utf-8", "surrogatepass")
        k = draw(st.integers(0, len(data)))
        return data[:k] + draw(st.binary(max_size=8)) + data[k:]
    return text.encode(encoding, "replace")


@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(mutated())
def test_text_mutations_load_or_fail_with_located_lines(data):
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "s.yaml"
        path.write_bytes(data)
        try:
            load_scenario(path)
        except ScenarioError as exc:
            assert exc.problems
            for problem in exc.problems:
                text = str(problem)
                assert "\n" not in text and FORMAT.match(text), text
                assert not CONTROL.search(text), repr(text)
