"""The package's architecture, read from every module's source with `ast`: imports go one way
(cli -> figures -> atlas -> engine), no private name crosses a module boundary, the numerics
import no user-interface or plotting library, and the engine prints nothing."""
import ast
from pathlib import Path

import pytest

PKG = Path(__file__).resolve().parents[1] / "hexatlas"
#: layers, lowest first; a module may import its own layer and those below it.  "hexatlas"
#: is the package's public face (__init__: hexatlas.transition, engine_fingerprint), above
#: the engine.
LAYERS = ["engine", "hexatlas", "atlas", "figures", "cli"]
NUMERICS = {"engine", "atlas"}
UI_LIBRARIES = {"click", "matplotlib", "tqdm"}


def modules():
    for f in sorted(PKG.rglob("*.py")):
        rel = f.relative_to(PKG.parent).with_suffix("")
        parts = list(rel.parts)
        is_pkg = parts[-1] == "__init__"
        if is_pkg:
            parts = parts[:-1]
        yield ".".join(parts), is_pkg, f


MODULES = list(modules())
IDS = [m for m, _, _ in MODULES]


def layer(module: str) -> str:
    if module == "hexatlas.__main__":      # `python -m hexatlas`: the command line
        return "cli"
    parts = module.split(".")
    return parts[1] if len(parts) > 1 and parts[1] in LAYERS else "hexatlas"


def imports(module: str, is_pkg: bool, tree):
    """(absolute module imported, names imported from it or None, line) for every import
    statement, function-level ones included."""
    package = module if is_pkg else module.rsplit(".", 1)[0]
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for a in node.names:
                yield a.name, None, node.lineno
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - (node.level - 1)]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module
            yield target, [a.name for a in node.names], node.lineno


def test_every_module_is_seen():
    assert {"hexatlas.engine.result", "hexatlas.figures.drawing", "hexatlas.cli.main",
            "hexatlas.atlas.pathcache"} <= set(IDS)


#: the standard library's documented public names that begin with an underscore
PUBLIC_UNDERSCORED = {"os._exit"}


@pytest.mark.parametrize("module,is_pkg,path", MODULES, ids=IDS)
def test_no_private_name_crosses_a_module(module, is_pkg, path):
    tree = ast.parse(path.read_text(), str(path))
    bad = [f"{path.name}:{line}: from {target} import {n}"
           for target, names, line in imports(module, is_pkg, tree) if names
           for n in names if n.startswith("_") and not n.startswith("__")]
    # nor reached through an imported module: hexatlas_module._name
    imported = {a.asname or a.name.split(".")[0] for node in ast.walk(tree)
                if isinstance(node, (ast.Import, ast.ImportFrom)) for a in node.names}
    bad += [f"{path.name}:{node.lineno}: {node.value.id}.{node.attr}" for node in ast.walk(tree)
            if isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name)
            and node.value.id in imported and node.attr.startswith("_") and not node.attr.startswith("__")
            and f"{node.value.id}.{node.attr}" not in PUBLIC_UNDERSCORED]
    assert not bad, bad


@pytest.mark.parametrize("module,is_pkg,path", MODULES, ids=IDS)
def test_imports_go_one_way(module, is_pkg, path):
    """cli -> figures -> atlas -> (hexatlas) -> engine, never back; numerics (engine, atlas)
    import no click, matplotlib or tqdm; the figures no click."""
    tree = ast.parse(path.read_text(), str(path))
    mine = layer(module)
    bad = []
    for target, _, line in imports(module, is_pkg, tree):
        top = target.split(".")[0]
        if top == "hexatlas":
            theirs = layer(target)
            if LAYERS.index(theirs) > LAYERS.index(mine):
                bad.append(f"{path.name}:{line}: {mine} imports {target} ({theirs})")
        elif top in UI_LIBRARIES and (mine in NUMERICS or (mine == "figures" and top == "click")):
            bad.append(f"{path.name}:{line}: {mine} imports {target}")
    assert not bad, bad


@pytest.mark.parametrize("module,is_pkg,path", [m for m in MODULES if layer(m[0]) == "engine"],
                         ids=[i for i in IDS if layer(i) == "engine"])
def test_engine_prints_nothing(module, is_pkg, path):
    tree = ast.parse(path.read_text(), str(path))
    bad = [f"{path.name}:{n.lineno}: print" for n in ast.walk(tree)
           if isinstance(n, ast.Call) and isinstance(n.func, ast.Name) and n.func.id == "print"]
    bad += [f"{path.name}:{n.lineno}: sys.{n.attr}" for n in ast.walk(tree)
            if isinstance(n, ast.Attribute) and isinstance(n.value, ast.Name) and n.value.id == "sys"
            and n.attr in ("stdout", "stderr")]
    assert not bad, bad


def test_the_checks_can_fail(tmp_path):
    """The import reader resolves relative imports: a figures module importing the CLI, or a
    private name, is caught."""
    src = "from ..cli.main import _ring\nfrom . import drawing\n"
    tree = ast.parse(src)
    found = list(imports("hexatlas.figures.x", False, tree))
    assert found[0][:2] == ("hexatlas.cli.main", ["_ring"]) and found[1][0] == "hexatlas.figures"
    assert LAYERS.index(layer(found[0][0])) > LAYERS.index(layer("hexatlas.figures.x"))
