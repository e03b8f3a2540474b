"""The package's layers point one way (docs/DESIGN.md, "The layers"): no module imports one on a higher
floor, and no modules import each other in a circle. Read from the source's own import statements
(function-level ones too), so a lazy import cannot hide a way back up."""

import ast
from pathlib import Path

import ahrs_viz

PACKAGE = Path(ahrs_viz.__file__).parent

# floor of each top-level module or subpackage; a module may import its own floor or lower ones
FLOORS = {
    # the foundation: conventions, the sample model, errors, limits, settings, the Earth, rest detection
    "__init__": 0,
    "errors": 0,
    "rotation": 0,
    "samples": 0,
    "resources": 0,
    "limits": 0,
    "rest": 0,
    "earth": 0,
    "metrics": 0,
    "config": 0,
    "jitcache": 0,  # where numba keeps the compiled functions (fusion/ and formats/ use it)
    "jit": 0,  # how a kernel is compiled or run as plain Python (fusion/ and sensors/ kernels use it)
    # what a sensor is and what the filters do with it (pure)
    "sensors": 1,
    "fusion": 1,
    "sim": 1,
    # the outside world: files, ports, the simulator as a source
    "formats": 2,
    "sources": 2,
    # the chain that runs it
    "estimator": 3,
    "history": 3,
    "pipeline": 3,
    "batch": 3,
    "offline": 3,  # the forward-backward estimate over any filter, beside batch (which runs it)
    # what a user looks at
    "replay": 4,
    "dashboard": 4,
    # what a user types
    "commands": 5,
    "cli": 5,
    "precompile": 5,  # the package build's step: compiles every filter's kernels into the package
    "__main__": 6,
}


def modules() -> dict[str, Path]:
    out = {}
    for p in PACKAGE.rglob("*.py"):
        parts = ("ahrs_viz",) + p.relative_to(PACKAGE).with_suffix("").parts
        out[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = p
    return out


MODULES = modules()


def _resolve(name: str) -> str:
    while name not in MODULES and "." in name:
        name = name.rsplit(".", 1)[0]
    return name


def imports(name: str) -> set[str]:
    path = MODULES[name]
    package = name if path.name == "__init__.py" else name.rsplit(".", 1)[0]
    found = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            found |= {_resolve(a.name) for a in node.names if a.name.split(".")[0] == "ahrs_viz"}
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                full = ".".join(base + ([node.module] if node.module else []))
            else:
                full = node.module or ""
            if full.split(".")[0] == "ahrs_viz":
                found |= {_resolve(f"{full}.{a.name}") for a in node.names}
    if name == "ahrs_viz.cli":  # it loads each command by name (importlib)
        found |= {m for m in MODULES if m.startswith("ahrs_viz.commands.")}
    return found - {name}


GRAPH = {m: imports(m) for m in MODULES}


def floor(name: str) -> int:
    top = name.split(".")[1] if "." in name else "__init__"
    assert top in FLOORS, f"{name}: a new top-level module; give it a floor in FLOORS (and docs/DESIGN.md)"
    return FLOORS[top]


def test_no_module_imports_a_higher_floor():
    up = sorted(
        f"{a} (floor {floor(a)}) imports {b} (floor {floor(b)})"
        for a, deps in GRAPH.items()
        for b in deps
        if floor(b) > floor(a)
    )
    assert not up, "\n".join(up)


def test_no_modules_import_each_other_in_a_circle():
    # Tarjan's strongly connected components: any with two or more modules is a circle
    index, low, stack, on, circles = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in sorted(GRAPH[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                circles.append(sorted(comp))

    for v in sorted(GRAPH):
        if v not in index:
            visit(v)
    assert not circles, "\n".join(", ".join(c) for c in circles)


def test_the_check_sees_imports_at_every_depth():
    """The graph is read, not assumed: a lazy import inside a function counts (formats reads a recording
    through the decoder in sensors; the CLI loads its commands by name)."""
    assert "ahrs_viz.sensors.device" in GRAPH["ahrs_viz.formats.recording"]
    assert "ahrs_viz.commands.simulate" in GRAPH["ahrs_viz.cli"]
    assert "ahrs_viz.rest" in GRAPH["ahrs_viz.replay.markers"]
