"""Imports point one way: orni_sim (bottom) <- orni_control <- orni (top).

Scans every source file with the ast module, so lazy imports inside functions count too.
"""
import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
FORBIDDEN = {
    "orni_sim": ROOT / "orni_sim" / "orni_sim",
    "orni_control": ROOT / "orni_control" / "orni_control",
}
ABOVE = {"orni_sim": {"orni", "orni_control"}, "orni_control": {"orni"}}
PURE_CORES = [ROOT / "orni_sim" / "orni_sim" / "model", ROOT / "orni_control" / "orni_control" / "core"]


def _imports(path: Path):
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for a in node.names:
                yield node.lineno, a.name
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            yield node.lineno, node.module


@pytest.mark.parametrize("pkg", sorted(FORBIDDEN))
def test_no_upward_imports(pkg):
    files = sorted(FORBIDDEN[pkg].rglob("*.py"))
    assert len(files) > 5, f"expected the {pkg} sources under {FORBIDDEN[pkg]}"
    bad = [f"{f.relative_to(ROOT)}:{ln}: {mod}" for f in files for ln, mod in _imports(f)
           if mod.split(".")[0] in ABOVE[pkg]]
    assert bad == [], "upward imports:\n" + "\n".join(bad)


def test_pure_cores_do_not_import_rclpy():
    files = [f for d in PURE_CORES for f in sorted(d.rglob("*.py"))]
    assert len(files) >= 10
    bad = [f"{f.relative_to(ROOT)}:{ln}: {mod}" for f in files for ln, mod in _imports(f)
           if mod.split(".")[0] in {"rclpy", "rosidl_runtime_py", "orni_msgs"}]
    assert bad == [], "ROS imports in the pure cores:\n" + "\n".join(bad)


MODEL = ROOT / "orni_sim" / "orni_sim" / "model"
#: imports allowed below module top: optional dependencies only
OPTIONAL = {"numba", "matplotlib"}


def _model_graph():
    """{model module: set of model modules it imports, at any depth of the file}; the modules of
    subpackages by dotted name (``kernels`` = its ``__init__``, ``kernels.wing``, ...)."""
    mods = {}
    for f in MODEL.rglob("*.py"):
        parts = f.relative_to(MODEL).with_suffix("").parts
        parts = parts[:-1] if parts[-1] == "__init__" else parts
        if parts:
            mods[".".join(parts)] = f
    graph = {}
    for name, f in mods.items():
        deps = set()
        tree = ast.parse(f.read_text(encoding="utf-8"), filename=str(f))
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                if node.module == "orni_sim.model" or node.module.startswith("orni_sim.model."):
                    base = node.module[len("orni_sim.model."):] if node.module != "orni_sim.model" else ""
                    for a in node.names:
                        sub = f"{base}.{a.name}" if base else a.name
                        deps.add(sub if sub in mods else base)
            elif isinstance(node, ast.Import):
                deps.update(a.name[len("orni_sim.model."):] for a in node.names
                            if a.name.startswith("orni_sim.model."))
        graph[name] = (deps & set(mods)) - {name}
    return graph


def _assert_no_circles(graph, skip=lambda n, d: False):
    """Depth-first search of ``graph`` (module -> set of modules it imports): fails on the first circle."""
    state = {}

    def visit(n, path):
        state[n] = "open"
        for d in sorted(graph[n]):
            if skip(n, d):
                continue
            assert state.get(d) != "open", "import circle: " + " -> ".join(path + [d])
            if d not in state:
                visit(d, path + [d])
        state[n] = "done"

    for n in sorted(graph):
        if n not in state:
            visit(n, [n])


def test_model_has_no_import_circles():
    """orni_sim.model imports form a DAG (no backend <-> dynamics, plant <-> trim, kernels.wing <->
    kernels.dynamics, ...), lazy imports included."""
    graph = _model_graph()
    parts = {"kernels." + p for p in ("layout", "wing", "tail", "multibody", "dynamics", "episode")}
    assert {"kernels", "backend", "dynamics", "plant", "trim", "wing_mst", "tail", "state"} | parts <= set(graph)
    _assert_no_circles(graph)
    # the implementation depends on nothing of the project above it: its modules import only each other
    for n in {"kernels"} | parts:
        assert all(d.startswith("kernels.") for d in graph[n]), (n, graph[n])
    assert graph["kernels.layout"] == set() and graph["kernels.episode"] == set()
    assert graph["kernels.dynamics"] == {"kernels.layout", "kernels.wing", "kernels.tail", "kernels.multibody"}


@pytest.mark.parametrize("path", sorted(MODEL.rglob("*.py")) + [ROOT / "orni_control" / "orni_control" / "core" /
                                                                  "dynamic_inverse.py"],
                         ids=lambda p: str(p.relative_to(ROOT)))
def test_imports_at_module_top(path):
    """Every import of the flight model (and of the inverse that uses it) is at module level, except the
    optional dependencies (numba inside kernelkit's try block is module level too; matplotlib for plots)."""
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    top = set(id(n) for n in tree.body)
    for n in tree.body:                        # module-level try/except blocks count as top
        if isinstance(n, ast.Try):
            top.update(id(m) for m in n.body + [s for h in n.handlers for s in h.body])
    bad = []
    for node in ast.walk(tree):
        if isinstance(node, (ast.Import, ast.ImportFrom)) and id(node) not in top:
            names = [a.name for a in node.names] if isinstance(node, ast.Import) else [node.module or ""]
            if not all(nm.split(".")[0] in OPTIONAL for nm in names):
                bad.append(f"{path.name}:{node.lineno}: {names}")
    assert bad == [], "imports below module top:\n" + "\n".join(bad)


def test_oracles_stay_in_the_tests():
    """The independent oracles (tests/oracles) are test code: no package module imports them, and the
    package holds no copy of them (one physics source: orni_sim/model/kernels/)."""
    assert (ROOT / "tests" / "oracles" / "multibody.py").is_file()
    assert (ROOT / "tests" / "oracles" / "appendix_a_plain.py").is_file()
    assert not (MODEL / "multibody.py").exists() and not (ROOT / "benchmarks" / "appendix_a_plain.py").exists()
    pkgs = [ROOT / "orni_sim" / "orni_sim", ROOT / "orni_control" / "orni_control", ROOT / "orni"]
    bad = [f"{f.relative_to(ROOT)}:{ln}: {mod}" for d in pkgs for f in sorted(d.rglob("*.py"))
           for ln, mod in _imports(f) if mod.split(".")[0] in {"oracles", "tests", "appendix_a_plain", "multibody"}
           or mod == "orni_sim.model.multibody"]
    assert bad == [], "\n".join(bad)


# ------------------------------------------------------------------------------------------------
# The whole project: layers in the folders, one way, no circles, project imports at module top
PACKAGES = {"orni_sim": ROOT / "orni_sim" / "orni_sim", "orni_control": ROOT / "orni_control" / "orni_control",
            "orni": ROOT / "orni"}
#: bottom (0) to top: a module may import its own unit and the units below it, never above
LAYERS = {"orni_sim.base": 0, "orni_sim.model": 1, "orni_sim.scenario": 2, "orni_sim.ros": 2, "orni_sim.plant_run": 3,
          "orni_sim.nodes": 4, "orni_control.core": 5, "orni_control.nodes": 6, "orni": 7}
_PROJECT = {"orni", "orni_sim", "orni_control"}


def _unit(mod: str) -> str:
    parts = mod.split(".")
    if parts[0] == "orni":
        return "orni"
    return ".".join(parts[:2]) if len(parts) > 1 else parts[0]


def _modules():
    for pkg, root in PACKAGES.items():
        for f in sorted(root.rglob("*.py")):
            rel = f.relative_to(root).with_suffix("").parts
            name = ".".join((pkg,) + rel).removesuffix(".__init__")
            yield name, f


def test_every_unit_has_a_layer():
    units = {_unit(n) for n, f in _modules() if n.count(".") >= 1 or n == "orni"}
    units -= {"orni_sim.__init__", "orni_control.__init__"}
    assert units - {"orni_sim", "orni_control"} <= set(LAYERS), units - set(LAYERS)
    assert {"orni_sim.base", "orni_sim.ros", "orni_sim.model", "orni_control.core"} <= units


def test_imports_point_down_the_layers():
    bad = []
    for name, f in _modules():
        me = _unit(name)
        if me not in LAYERS:                     # the package __init__ files
            continue
        for ln, mod in _imports(f):
            if mod.split(".")[0] not in _PROJECT:
                continue
            other = _unit(mod)
            if other in LAYERS and other != me and LAYERS[other] >= LAYERS[me]:
                bad.append(f"{f.relative_to(ROOT)}:{ln}: {me} (layer {LAYERS[me]}) imports {mod} (layer {LAYERS[other]})")
    assert bad == [], "imports that do not point down:\n" + "\n".join(bad)


def test_no_import_circles_in_the_project():
    names = dict(_modules())
    graph = {}
    for name, f in names.items():
        deps = set()
        for _ln, mod in _imports(f):
            # `from a.b import c` may name the module a.b.c
            for cand in (mod, mod.rsplit(".", 1)[0]):
                if cand in names and cand != name:
                    deps.add(cand)
                    break
        graph[name] = deps
    assert len(graph) > 60
    # a package and its own modules are not a circle
    _assert_no_circles(graph, skip=lambda n, d: d.startswith(n + ".") or n.startswith(d + "."))


def test_project_imports_at_module_top_everywhere():
    """No project import inside a function or class body (the import graph is visible at the top)."""
    bad = []
    for _name, f in _modules():
        tree = ast.parse(f.read_text(encoding="utf-8"), filename=str(f))
        for node in ast.walk(tree):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
                for n in ast.walk(node):
                    mod = n.module if isinstance(n, ast.ImportFrom) else (
                        n.names[0].name if isinstance(n, ast.Import) else None)
                    if mod and mod.split(".")[0] in _PROJECT | {"orni_msgs"}:
                        bad.append(f"{f.relative_to(ROOT)}:{n.lineno}: {mod}")
    assert bad == [], "project imports below module top:\n" + "\n".join(bad)


NODE_MODULES = [ROOT / "orni_sim" / "orni_sim" / "nodes" / "plant_node.py",
                ROOT / "orni_control" / "orni_control" / "nodes" / "mrac_node.py",
                ROOT / "orni_control" / "orni_control" / "nodes" / "pilot_node.py",
                ROOT / "orni" / "nodes" / "recorder_node.py", ROOT / "orni" / "nodes" / "viewer_node.py"]


@pytest.mark.parametrize("path", NODE_MODULES, ids=lambda p: p.name)
def test_nodes_are_thin(path):
    """A node module: under 300 lines, a module-level Node class (no factory), no function over 120 lines."""
    src = path.read_text(encoding="utf-8")
    tree = ast.parse(src)
    assert len(src.splitlines()) < 300
    classes = [n for n in tree.body if isinstance(n, ast.ClassDef) and any(
        getattr(b, "id", getattr(b, "attr", "")) == "Node" for b in n.bases)]
    assert len(classes) == 1, "one module-level rclpy Node class"
    longest = max(n.end_lineno - n.lineno + 1 for n in ast.walk(tree) if isinstance(n, ast.FunctionDef))
    assert longest <= 120
    nested = [n.name for f in ast.walk(tree) if isinstance(f, ast.FunctionDef)
              for n in ast.walk(f) if isinstance(n, ast.ClassDef)]
    assert nested == [], f"classes built inside functions: {nested}"
