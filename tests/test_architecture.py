"""The package's shape: the layers import one way, no module imports another that imports it
back (directly or around a circle, at module level or inside a function), and no module
outside a controller's own names a controller."""

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "vsps_toolbox"
#: The layers, lowest first (docs/architecture.md); ``errors`` and ``search`` import none.
LAYERS = {"errors": -1, "search": -1, "params": 0, "symbolic": 1, "models": 2, "linear": 3,
          "controllers": 4, "simulation": 5, "plotting": 5, "cases": 6, "network": 6,
          "optimal": 7, "studies": 8, "cli": 9}


def _modules() -> dict[str, Path]:
    out = {}
    for p in PACKAGE.rglob("*.py"):
        parts = list(p.relative_to(ROOT).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = p
    return out


def _lazy_exports(path: Path) -> dict[str, str]:
    """A package's ``_EXPORTS`` (name -> relative module) of its lazy ``__getattr__``."""
    for node in ast.parse(path.read_text()).body:
        if isinstance(node, ast.Assign) and any(getattr(t, "id", "") == "_EXPORTS"
                                                for t in node.targets):
            try:
                return ast.literal_eval(node.value)
            except ValueError:  # built with dict.fromkeys: the top-level package
                return {}
    return {}


def _imports() -> dict[str, set[str]]:
    """Module -> the package's modules it imports (anywhere in it, functions included;
    a name taken from a lazy package counts as its defining module)."""
    mods = _modules()
    edges: dict[str, set[str]] = {}
    for name, path in mods.items():
        is_pkg = path.name == "__init__.py"
        found: set[str] = set()
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom):
                if node.level:
                    base = name.split(".") if is_pkg else name.split(".")[:-1]
                    base = base[:len(base) - node.level + 1]
                    target = ".".join(base + ([node.module] if node.module else []))
                else:
                    target = node.module or ""
                if not target.startswith("vsps_toolbox"):
                    continue
                for alias in node.names:
                    sub = f"{target}.{alias.name}"
                    if sub in mods:
                        found.add(sub)
                    elif target in mods and mods[target].name == "__init__.py":
                        rel = _lazy_exports(mods[target]).get(alias.name)
                        found.add(f"{target}{rel}" if rel else target)
                    else:
                        found.add(target)
            elif isinstance(node, ast.Import):
                found |= {a.name for a in node.names if a.name.startswith("vsps_toolbox")}
        edges[name] = {m for m in found if m in mods and m != name}
    return edges


def _layer(module: str) -> str:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else ""


def test_layers_import_downward_only():
    upward = [(m, t) for m, ts in _imports().items() for t in ts
              if _layer(m) in LAYERS and _layer(t) in LAYERS
              and LAYERS[_layer(t)] > LAYERS[_layer(m)]]
    assert not upward, upward


def test_no_import_circle():
    edges = _imports()
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    circles = []

    def visit(v):  # Tarjan's strongly connected components
        index[v] = low[v] = len(index)
        stack.append(v)
        for w in edges.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                circles.append(sorted(comp))

    for v in edges:
        if v not in index:
            visit(v)
    assert not circles, circles


def test_controller_names_only_in_their_own_modules():
    """``"vic"`` and ``"ampc"`` as strings of code (not a docstring's prose or examples)
    appear in the package only in the controllers' own modules: everything else reads the
    registry."""
    own = ("vsps_toolbox/controllers/vic.py", "vsps_toolbox/controllers/ampc/")
    found = []
    for path in _modules().values():
        rel = path.relative_to(ROOT).as_posix()
        if rel.startswith(own):
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Constant) and node.value in ("vic", "ampc"):
                found.append(f"{rel}:{node.lineno}: {node.value!r}")
    assert not found, "\n".join(found)
