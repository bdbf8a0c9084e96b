"""Read a YAML scenario with bounded work, keeping every node's place in the file.

PyYAML shares the node of an anchor among its aliases, so a file of a few hundred bytes
("billion laughs") can stand for billions of values, and one that nests deeply, or whose
anchor contains its own alias, makes every recursive walk fail.  Here the file size, the
nesting depth, the number of aliases and the size and depth *after* alias expansion are
bounded before anything walks the tree; each alias gets a node of its own carrying the
alias's line, so errors point at the alias, not at its anchor.
"""

from __future__ import annotations

import copy
import re
from pathlib import Path

import yaml

from radarplan.common.files import FileProblem, read_text

MAX_FILE_BYTES = 1 << 20
MAX_DEPTH = 40            # nesting as written
MAX_EXPANDED_DEPTH = 60   # nesting once aliases are expanded
MAX_ALIASES = 1000
MAX_EXPANDED_NODES = 200_000
MAX_INT_DIGITS = 30
STR_TAG = "tag:yaml.org,2002:str"
MERGE_TAG = "tag:yaml.org,2002:merge"


class YamlProblem(Exception):
    """A file that cannot be read as a bounded YAML document, and where."""

    def __init__(self, line: int | None, column: int | None, message: str):
        super().__init__(message)
        self.line, self.column, self.message = line, column, message


def _fail(mark, message: str) -> YamlProblem:
    return YamlProblem(mark.line + 1 if mark else None, mark.column + 1 if mark else None,
                       message)


class _BoundedLoader(yaml.SafeLoader):
    def __init__(self, stream):
        super().__init__(stream)
        self._depth = 0
        self._aliases = 0

    def compose_node(self, parent, index):
        if self.check_event(yaml.AliasEvent):
            mark = self.peek_event().start_mark
            self._aliases += 1
            if self._aliases > MAX_ALIASES:
                raise _fail(mark, f"too many aliases (more than {MAX_ALIASES})")
            anchored = super().compose_node(parent, index)
            node = copy.copy(anchored)
            node.start_mark, node.anchor_mark = mark, anchored.start_mark
            return node
        self._depth += 1
        if self._depth > MAX_DEPTH:
            raise _fail(self.peek_event().start_mark,
                        f"nested deeper than {MAX_DEPTH} levels")
        try:
            return super().compose_node(parent, index)
        finally:
            self._depth -= 1

    def construct_object(self, node, deep=False):
        try:
            return super().construct_object(node, deep)
        except (ValueError, TypeError, OverflowError, AttributeError, IndexError) as exc:
            # An explicit tag the value does not fit (!!int abc, !!float [1], an empty
            # !!float, which PyYAML indexes past its end).
            tag = node.tag.rsplit(":", 1)[-1]
            raise _fail(node.start_mark, f"the value cannot be read as {tag} "
                                         f"({type(exc).__name__})") from None


def _construct_int(loader, node):
    digits = node.value.replace("_", "").lstrip("+-")
    if len(digits) > MAX_INT_DIGITS:
        raise _fail(node.start_mark, f"a number of {len(digits)} digits is too long "
                                     f"(at most {MAX_INT_DIGITS})")
    return yaml.SafeLoader.construct_yaml_int(loader, node)


_BoundedLoader.add_constructor("tag:yaml.org,2002:int", _construct_int)
# YAML 1.1 (PyYAML) reads 1e-6 and 2.5e3 as text, since its floats need a dot and a signed
# exponent; YAML 1.2 and every user read them as numbers.
_BoundedLoader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?([0-9][0-9_]*(\.[0-9_]*)?|\.[0-9_]+)[eE][-+]?[0-9]+$"),
    list("-+0123456789."))


def _check_expansion(root: yaml.Node) -> None:
    """Size and depth of the tree with every alias expanded, each shared part counted
    once per use but walked once; a part that contains itself is refused."""
    sizes: dict[int, tuple[int, int]] = {}
    active: set[int] = set()
    biggest: list = [0, None]

    def visit(node, depth: int) -> tuple[int, int]:
        if depth > MAX_DEPTH + MAX_EXPANDED_DEPTH:
            raise _fail(node.start_mark, f"nested deeper than {MAX_EXPANDED_DEPTH} levels "
                                         "once aliases are expanded")
        if isinstance(node, yaml.ScalarNode):
            return 1, 1
        key = id(node.value)
        if key in sizes:
            return sizes[key]
        if key in active:
            raise _fail(node.start_mark, "an alias refers to a node that contains it "
                                         "(recursive anchor)")
        active.add(key)
        children = ([c for pair in node.value for c in pair]
                    if isinstance(node, yaml.MappingNode) else node.value)
        size, deepest = 1, 0
        for child in children:
            s, d = visit(child, depth + 1)
            size += s
            deepest = max(deepest, d)
            if size > MAX_EXPANDED_NODES and biggest[1] is None:
                biggest[1] = child.start_mark
        active.discard(key)
        sizes[key] = (size, deepest + 1)
        return sizes[key]

    size, depth = visit(root, 0)
    if size > MAX_EXPANDED_NODES:
        raise _fail(biggest[1], f"too large once aliases are expanded ({size} values; "
                                f"at most {MAX_EXPANDED_NODES})")
    if depth > MAX_EXPANDED_DEPTH:
        raise _fail(root.start_mark, f"nested {depth} levels deep once aliases are "
                                     f"expanded (at most {MAX_EXPANDED_DEPTH})")


def non_text_keys(root: yaml.Node):
    """(key node) of every mapping key that is not text, each shared mapping once."""
    seen: set[int] = set()
    stack = [root]
    while stack:
        node = stack.pop()
        if isinstance(node, yaml.ScalarNode) or id(node.value) in seen:
            continue
        seen.add(id(node.value))
        if isinstance(node, yaml.MappingNode):
            for k, v in node.value:
                if k.tag not in (STR_TAG, MERGE_TAG):
                    yield k
                stack.append(v)
        else:
            stack.extend(node.value)


def read_limited(path: Path) -> str:
    """The file's text; YamlProblem (no line) when it is not a small regular UTF-8 file."""
    try:
        return read_text(path, MAX_FILE_BYTES)
    except FileProblem as exc:
        if exc.message == "is a directory, not a file":
            raise YamlProblem(None, None, "is a directory, not a scenario file") from None
        raise YamlProblem(None, None, exc.message) from None


def compose(text: str, inspect=None) -> tuple[object, yaml.Node | None]:
    """(data, root node) of one YAML document, with the bounds above enforced;
    ``inspect(root)`` sees the tree as written, before merge keys (``<<``) are merged
    into it."""
    loader = None
    try:
        loader = _BoundedLoader(text)
        root = loader.get_single_node()
        if root is None:
            return None, None
        _check_expansion(root)
        if inspect is not None:
            inspect(root)
        return loader.construct_document(root), root
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        reason = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        raise _fail(mark, f"YAML syntax error: {reason}") from None
    except RecursionError:
        raise YamlProblem(None, None, "nested too deeply") from None
    finally:
        if loader is not None:
            loader.dispose()
