"""The package's structure as ARCHITECTURE.md draws it: rooms whose imports form no cycle, the
backend-free layers loading no backend library, and no backend named below the command line."""

import ast
import subprocess
import sys
from pathlib import Path

import pytest

from clasp_cli.backends import NAMES, REGISTRY, Backend, backend_class

PACKAGE = Path(__file__).resolve().parents[1] / "python" / "clasp_cli"
BACKEND_LIBRARIES = ("mujoco", "dynamixel_sdk", "pyrealsense2", "pyzed")


def room(path: Path) -> str:
    """A module's room: its folder under clasp_cli (or the module itself, at the top)."""
    rel = path.relative_to(PACKAGE)
    return rel.parts[0] if len(rel.parts) > 1 else rel.stem


def imported_rooms(path: Path) -> set[str]:
    """The rooms a module imports, at its top or inside its functions."""
    tree = ast.parse(path.read_text())
    package = path.relative_to(PACKAGE).parent.parts
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.level > 0:
            base = package[: len(package) - (node.level - 1)] if node.level > 1 else package
            parts = (*base, *(node.module.split(".") if node.module else ()))
            if parts:
                found.add(parts[0])
            else:  # `from .. import transforms`: a module at the top is a room, a name is the package's own
                found.update(
                    a.name if (PACKAGE / a.name).is_dir() or (PACKAGE / f"{a.name}.py").is_file() else "__init__"
                    for a in node.names
                )
        elif isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("clasp_cli."):
            found.add(node.module.split(".")[1])
    return found


def room_graph() -> dict[str, set[str]]:
    graph: dict[str, set[str]] = {}
    for path in PACKAGE.rglob("*.py"):
        r = room(path)
        graph.setdefault(r, set()).update(x for x in imported_rooms(path) if x != r)
    return graph


def find_cycle(graph):
    state, stack = {}, []

    def visit(node):
        state[node] = "open"
        stack.append(node)
        for nxt in sorted(graph.get(node, ())):
            if state.get(nxt) == "open":
                return stack[stack.index(nxt) :] + [nxt]
            if nxt not in state:
                cycle = visit(nxt)
                if cycle:
                    return cycle
        state[node] = "done"
        stack.pop()
        return None

    for node in sorted(graph):
        if node not in state:
            cycle = visit(node)
            if cycle:
                return cycle
    return None


def test_rooms_import_each_other_without_a_cycle():
    graph = room_graph()
    assert {"cli", "backends", "harvest", "control", "sim", "devices"} <= set(graph)  # the walk found the rooms
    assert find_cycle(graph) is None, " -> ".join(find_cycle(graph))


def test_the_cycle_finder_finds_a_cycle():
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert find_cycle({"a": {"b"}, "b": set()}) is None


@pytest.mark.parametrize(
    "module",
    [
        "clasp_cli.control.gripper",
        "clasp_cli.control.harvest",
        "clasp_cli.planning.grasp",
        "clasp_cli.planning.scan",
        "clasp_cli.planning.motion",
        "clasp_cli.planning.fast_motion",
        "clasp_cli.planning.cluster_order",
        "clasp_cli.planning.reach",
        "clasp_cli.perception.local_stage",
        "clasp_cli.perception.global_stage",
        "clasp_cli.perception.detector_choice",
        "clasp_cli.perception.sliced",
        "clasp_cli.data.camera_evaluation",
        "clasp_cli.harvest.loop",
        "clasp_cli.harvest.perceive",
        "clasp_cli.harvest.gripper_test",
        "clasp_cli.force.sweep",
        "clasp_cli.calib.handeye",
        "clasp_cli.site",
        "clasp_cli.backends",
    ],
)
def test_backend_free_layers_load_no_backend_library(module):
    code = f"import sys, {module}; print(','.join(m for m in {BACKEND_LIBRARIES!r} if m in sys.modules))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.strip()
    assert out == "", f"importing {module} loads {out}"


def compared_names(path: Path) -> list[str]:
    """Backend names a module compares something with (`backend == "sim"`, `in ("sim", ...)`)."""
    hits = []
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Compare):
            for operand in (node.left, *node.comparators):
                values = operand.elts if isinstance(operand, (ast.Tuple, ast.List, ast.Set)) else [operand]
                hits += [v.value for v in values if isinstance(v, ast.Constant) and v.value in NAMES]
    return hits


def test_no_backend_is_named_below_the_command_line():
    offenders = {
        str(p.relative_to(PACKAGE)): compared_names(p)
        for p in PACKAGE.rglob("*.py")
        if room(p) not in ("cli", "backends")
    }
    assert {p: names for p, names in offenders.items() if names} == {}


def test_the_name_finder_sees_a_comparison(tmp_path):
    f = tmp_path / "m.py"
    f.write_text('if backend == "sim" or kind in ("hw", "other"):\n    pass\n')
    assert compared_names(f) == ["sim", "hw"]


def test_every_registered_backend_is_a_backend_of_its_name():
    assert set(NAMES) == set(REGISTRY) == {"sim", "emulated", "hw"}
    for name in NAMES:
        cls = backend_class(name)
        assert issubclass(cls, Backend) and cls.name == name


@pytest.mark.parametrize("module, a_binding", [("_native", "def pose_residual_bounded("), ("_bands", "class Bands:")])
def test_the_shipped_stubs_are_the_native_modules_own(tmp_path, module, a_binding):
    """python/clasp_cli/_native.pyi and _bands.pyi are what pybind11-stubgen makes of the built
    modules (`make stubs` writes them): a binding changed without its stub fails here."""
    subprocess.run(
        [sys.executable, "-m", "pybind11_stubgen", f"clasp_cli.{module}", "-o", str(tmp_path)],
        check=True,
        capture_output=True,
    )
    generated = (tmp_path / "clasp_cli" / f"{module}.pyi").read_text()
    assert a_binding in generated
    assert generated == (PACKAGE / f"{module}.pyi").read_text()
