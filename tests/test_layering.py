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
