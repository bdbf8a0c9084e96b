"""The package's layers run one way: each module imports only from its own layer and those
below it (read from the source with ast, imports inside functions included)."""

import ast

from conftest import ROOT

LAYERS = ["common", "inputs", "physics", "planning", "results", "app"]
PACKAGE = ROOT / "radarplan"


def _layer(module: str) -> int | None:
    parts = module.split(".")
    if parts[0] != "radarplan" or len(parts) < 2:
        return None
    return LAYERS.index(parts[1]) if parts[1] in LAYERS else None


def _imports(path):
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            yield node.lineno, node.module
            if node.module == "radarplan":
                for alias in node.names:
                    yield node.lineno, f"radarplan.{alias.name}"
        elif isinstance(node, ast.Import):
            for alias in node.names:
                yield node.lineno, alias.name


def test_every_module_lives_in_a_layer():
    loose = [p.name for p in PACKAGE.glob("*.py") if p.name not in ("__init__.py", "__main__.py")]
    assert not loose, loose


def test_no_module_imports_from_a_layer_above_its_own():
    upward = []
    for path in sorted(PACKAGE.rglob("*.py")):
        own = _layer(".".join(path.relative_to(ROOT).with_suffix("").parts))
        if own is None:
            continue
        for line, module in _imports(path):
            theirs = _layer(module)
            if theirs is not None and theirs > own:
                upward.append(f"{path.relative_to(ROOT)}:{line}: {module}")
    assert not upward, "\n".join(upward)


def test_the_ocp_layer_knows_nothing_of_radars():
    for path in (PACKAGE / "planning" / "ocp").rglob("*.py"):
        for line, module in _imports(path):
            assert not module.startswith("radarplan.") or \
                module.startswith("radarplan.planning.ocp") or \
                module.startswith("radarplan.common"), f"{path.name}:{line}: {module}"


def _private(name: str) -> bool:
    return name.startswith("_") and not name.startswith("__")


def test_no_module_reads_another_modules_private_names():
    # A name is private to the module that defines it (as a function, class attribute,
    # field or ``self._x``); the standard library's ``os._exit`` and namedtuple's
    # ``_fields`` are their public API.
    public_api = {"_exit", "_fields", "_replace", "_asdict"}
    found = []
    for path in sorted(PACKAGE.rglob("*.py")):
        tree = ast.parse(path.read_text())
        own = set()
        for node in ast.walk(tree):
            if isinstance(node, (ast.FunctionDef, ast.ClassDef)):
                own.add(node.name)
            elif isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
                own.add(node.target.id)
            elif isinstance(node, ast.Attribute) and isinstance(node.ctx, ast.Store):
                own.add(node.attr)
            elif isinstance(node, ast.Assign):
                own.update(t.id for t in node.targets if isinstance(t, ast.Name))
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom) and (node.module or "").startswith("radarplan"):
                found += [f"{path.name}:{node.lineno}: {node.module}.{a.name}"
                          for a in node.names if _private(a.name)]
            elif isinstance(node, ast.Attribute) and _private(node.attr) and \
                    node.attr not in own | public_api:
                found.append(f"{path.name}:{node.lineno}: .{node.attr}")
    assert not found, "\n".join(found)


def test_the_code_names_no_case_of_a_corpus():
    # A setting says why its value in words; a generated case's id fits the code to it.
    import re

    found = [f"{p.relative_to(ROOT)}:{k}" for p in PACKAGE.rglob("*.py")
             for k, line in enumerate(p.read_text().splitlines(), start=1)
             if re.search(r"corpus-\d", line)]
    assert not found, found
