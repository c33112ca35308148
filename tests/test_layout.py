"""Imports flow one way (shared/DESIGN.md), read from the source with ``ast``.

Every ``import`` statement of every module under ``src/forehand`` counts, at module level and
inside functions. An import inside a function (or lambda) is *lazy*: it runs only when that
function is called, so it keeps a heavy package out of ``import`` time but still makes the
dependency. Class bodies run at import time and count as module level; imports under
``if TYPE_CHECKING:`` never run and are left out.
"""

from __future__ import annotations

import ast
from dataclasses import dataclass
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src"
PACKAGE = SRC / "forehand"
HEAVY = ("torch", "mujoco", "ur_analytic_ik")


@dataclass(frozen=True)
class Import:
    module: str  # the importing module, e.g. forehand.hrc.planning.occupancy
    target: str  # what it imports, resolved to an absolute dotted name
    line: int
    lazy: bool

    def __str__(self) -> str:
        where = f"{self.module} ({_file(self.module)}:{self.line})"
        return f"{where} imports {self.target}{' (lazily)' if self.lazy else ''}"


def _file(module: str) -> str:
    path = SRC / Path(*module.split("."))
    return str(
        (path / "__init__.py" if path.is_dir() else path.with_suffix(".py")).relative_to(SRC.parent)
    )


def _module_name(path: Path) -> str:
    parts = path.relative_to(SRC).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _is_type_checking(test: ast.expr) -> bool:
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING"
    )


def _targets(node: ast.Import | ast.ImportFrom, module: str, is_package: bool) -> list[str]:
    if isinstance(node, ast.Import):
        return [alias.name for alias in node.names]
    if node.level:  # relative: resolve against the importing module's package
        package = module.split(".")
        package = package if is_package else package[:-1]
        base = ".".join(package[: len(package) - node.level + 1])
        source = f"{base}.{node.module}" if node.module else base
    else:
        source = node.module or ""
    # `from a import b` may import the submodule a.b: count both names.
    return [source] + [f"{source}.{alias.name}" for alias in node.names if alias.name != "*"]


def _imports_of(path: Path) -> list[Import]:
    module = _module_name(path)
    is_package = path.name == "__init__.py"
    found: list[Import] = []

    def visit(node: ast.AST, lazy: bool) -> None:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.If) and _is_type_checking(child.test):
                for sub in child.orelse:  # the else branch does run
                    visit(ast.Module(body=[sub], type_ignores=[]), lazy)
                continue
            if isinstance(child, ast.Import | ast.ImportFrom):
                for target in _targets(child, module, is_package):
                    found.append(Import(module, target, child.lineno, lazy))
            inner = lazy or isinstance(child, ast.FunctionDef | ast.AsyncFunctionDef | ast.Lambda)
            visit(child, inner)

    visit(ast.parse(path.read_text(encoding="utf-8"), filename=str(path)), lazy=False)
    return found


IMPORTS = [i for path in sorted(PACKAGE.rglob("*.py")) for i in _imports_of(path)]
SUBPACKAGES = sorted(
    f"forehand.{p.name}" for p in PACKAGE.iterdir() if (p / "__init__.py").is_file()
)


def _within(name: str, *prefixes: str) -> bool:
    return any(name == p or name.startswith(p + ".") for p in prefixes)


def _violations(importers: tuple[str, ...], forbidden: tuple[str, ...], lazy_too: bool = True,
                exempt: tuple[str, ...] = ()) -> list[str]:  # fmt: skip
    return sorted(
        {
            str(i)
            for i in IMPORTS
            if _within(i.module, *importers)
            and not _within(i.module, *exempt)
            and _within(i.target, *forbidden)
            and (lazy_too or not i.lazy)
        }
    )


# (what it checks, importing modules, forbidden targets, lazy imports count too, exempt modules)
HRC = "forehand.hrc"
SAFE_AT_IMPORT = tuple(f"{HRC}.{p}" for p in ("cell", "arm", "safety", "perception", "planning"))
RULES = [
    ("sequencing and forecasting never import hrc",
     ("forehand.sequencing", "forehand.forecasting"), (HRC,), True, ()),
    ("sequencing never imports forecasting or torch",
     ("forehand.sequencing",), ("forehand.forecasting", "torch"), True, ()),
    ("forecasting never imports sequencing",
     ("forehand.forecasting",), ("forehand.sequencing",), True, ()),
    ("planning never imports sim or loop",
     (f"{HRC}.planning",), (f"{HRC}.sim", f"{HRC}.loop"), True, ()),
    ("cell, arm, safety, perception, planning: no torch or mujoco at module level",
     SAFE_AT_IMPORT, ("torch", "mujoco"), False, ()),
    ("cell, arm, safety, perception, planning: ur_analytic_ik only lazily",
     SAFE_AT_IMPORT, ("ur_analytic_ik",), False, ()),
    ("nothing outside hrc.sim imports mujoco at module level",
     ("forehand",), ("mujoco",), False, (f"{HRC}.sim",)),
    ("the real cell's optional packages (OpenCV, LiteRT, MCAP, Foxglove, ur_rtde) only lazily",
     ("forehand",), ("cv2", "ai_edge_litert", "mcap", "mcap_protobuf",
                     "foxglove_schemas_protobuf", "rtde_receive", "rtde_control", "rtde_io"),
     False, (f"{HRC}.recording.foxglove",)),  # Foxglove's messages: imported only lazily
    ("calibration, perception and recording never import the loop or the live runtime",
     (f"{HRC}.calibration", f"{HRC}.perception", f"{HRC}.recording"),
     (f"{HRC}.loop", f"{HRC}.live"), True, ()),
    ("the shared helpers import nothing from the forehand subpackages",
     ("forehand.settings", "forehand.atomic", "forehand.jit"), tuple(SUBPACKAGES), True, ()),
]  # fmt: skip


@pytest.mark.parametrize("rule", RULES, ids=[rule[0] for rule in RULES])
def test_imports_flow_one_way(rule):
    what, importers, forbidden, lazy_too, exempt = rule
    offending = _violations(importers, forbidden, lazy_too, exempt)
    assert not offending, f"{what}; offending imports:\n  " + "\n  ".join(offending)


def test_the_reader_sees_module_level_lazy_and_relative_imports():
    """The rules above are only as good as the reader: known imports of each kind are found."""
    found = {(i.module, i.target, i.lazy) for i in IMPORTS}
    assert ("forehand.forecasting.train", "torch", False) in found  # module level
    assert ("forehand.hrc.arm.ik", "ur_analytic_ik", True) in found  # inside a function
    assert ("forehand.forecasting.train", "forehand.forecasting.loss", False) in found  # relative
    assert any(i.module == "forehand.hrc.sim.scene" and i.target == "mujoco" for i in IMPORTS)
    assert {"forehand.forecasting", "forehand.hrc", "forehand.sequencing"} <= set(SUBPACKAGES)


def test_relative_imports_resolve_against_the_package():
    tree = ast.parse("from . import a\nfrom ..b import c\n")
    first, second = tree.body
    assert _targets(first, "forehand.hrc.arm.ik", False) == [
        "forehand.hrc.arm",
        "forehand.hrc.arm.a",
    ]
    assert _targets(second, "forehand.hrc.arm", True) == ["forehand.hrc.b", "forehand.hrc.b.c"]


def test_the_ur10e_dh_table_is_written_once():
    """a3 = -0.57155 m, the UR10e's forearm, appears as a literal only in arm/dh.py."""
    holders = sorted(
        _module_name(path)
        for path in PACKAGE.rglob("*.py")
        if any(
            isinstance(node, ast.Constant) and node.value == 0.57155
            for node in ast.walk(ast.parse(path.read_text(encoding="utf-8")))
        )
    )
    assert holders == ["forehand.hrc.arm.dh"]
