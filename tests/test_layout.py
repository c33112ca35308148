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
ABOVE_PLANNING = ("runtime", "scenario", "bench", "reports", "live")
SAFE_AT_IMPORT = tuple(f"{HRC}.{p}" for p in ("cell", "arm", "safety", "perception", "planning"))
RULES = [
    ("sequencing and forecasting never import hrc",
     ("forehand.sequencing", "forehand.forecasting"), (HRC,), True, ()),
    ("sequencing never imports forecasting or torch",
     ("forehand.sequencing",), ("forehand.forecasting", "torch"), True, ()),
    ("forecasting never imports sequencing",
     ("forehand.forecasting",), ("forehand.sequencing",), True, ()),
    ("planning never imports sim, the runtime, the scenario, the benchmark or the reports",
     (f"{HRC}.planning",), (f"{HRC}.sim", *(f"{HRC}.{p}" for p in ABOVE_PLANNING)), True, ()),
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
    ("calibration, perception and recording never import the runtime or what runs on it",
     (f"{HRC}.calibration", f"{HRC}.perception", f"{HRC}.recording"),
     tuple(f"{HRC}.{p}" for p in ABOVE_PLANNING), True, ()),
    ("the shared helpers import nothing from the forehand subpackages",
     ("forehand.settings", "forehand.atomic", "forehand.jit"), tuple(SUBPACKAGES), True, ()),
]  # fmt: skip


# The application's layers, bottom up: a module may import its own layer and those below it,
# never one above or beside it, at module level or lazily (an import inside a function is no
# way around the direction). Modules not named here (sequencing, forecasting, the shared
# helpers) are below every layer; the rules above keep their own direction.
#   the cell: the parts a cell is made of, and the track forecaster's model
#   runtime: the loop on interfaces (run_loop, LoopRun, clocks, jobs, timing, metrics) and the
#     one place a planner or forecaster spec is resolved (runtime.specs)
#   live: the real cell's runtime (camera, perception, a real or simulated arm, wall clock)
#   scenario: the simulated shift (a person with work, jobs, their forecasts and frames, the
#     seed splits), and the track forecaster's data and training, made from shifts
#   bench: the benchmarks (references, sweeps, the paper scenario's suite, executors)
#   reports: the demo, plots, videos
#   cli: the command line, on top of everything
CELL = ("cell", "arm", "sim", "perception", "safety", "planning", "calibration", "recording",
        "tracks")  # fmt: skip
TRACK_DATA = (f"{HRC}.tracks.record", f"{HRC}.tracks.train")  # they run (recorded) shifts
LAYERS = {
    "cell": tuple(f"{HRC}.{p}" for p in CELL),
    "runtime": (f"{HRC}.runtime",),
    "live": (f"{HRC}.live",),
    "scenario": (f"{HRC}.scenario", *TRACK_DATA),
    "bench": (f"{HRC}.bench",),
    "reports": (f"{HRC}.reports",),
    "cli": ("forehand.cli",),
}
MAY_IMPORT = {
    "cell": {"cell"},
    "runtime": {"cell", "runtime"},
    "live": {"cell", "runtime", "live"},  # never the simulated scenario
    "scenario": {"cell", "runtime", "scenario"},
    "bench": {"cell", "runtime", "scenario", "bench"},
    "reports": {"cell", "runtime", "scenario", "bench", "reports"},
    "cli": set(LAYERS),
}


def _layer(module: str) -> str | None:
    """The layer of ``module`` (its longest matching prefix: tracks.record is the scenario's)."""
    best = None
    for layer, prefixes in LAYERS.items():
        for prefix in prefixes:
            if _within(module, prefix) and (best is None or len(prefix) > len(best[1])):
                best = (layer, prefix)
    return best and best[0]


def _against_the_layers(imports) -> list[str]:
    found = set()
    for i in imports:
        mine, theirs = _layer(i.module), _layer(i.target)
        if mine is not None and theirs is not None and theirs not in MAY_IMPORT[mine]:
            found.add(f"{i} [{mine} -> {theirs}]")
    return sorted(found)


def test_every_hrc_package_has_a_layer():
    packages = {p.name for p in (PACKAGE / "hrc").iterdir() if p.is_dir() and any(p.glob("*.py"))}
    named = {prefix.split(".")[2] for ps in LAYERS.values() for prefix in ps if prefix.startswith(HRC)}
    assert packages == named, f"give {sorted(packages - named)} a layer (or drop {sorted(named - packages)})"


def test_imports_go_down_the_layers_lazily_too():
    offending = _against_the_layers(IMPORTS)
    assert not offending, "imports against the layers:\n  " + "\n  ".join(offending)


@pytest.mark.parametrize(
    ("module", "target"),
    [
        ("forehand.hrc.runtime.run", "forehand.hrc.scenario.shift"),
        ("forehand.hrc.scenario.shift", "forehand.hrc.reports.demo"),
        ("forehand.hrc.scenario.shift", "forehand.hrc.bench.suite"),
        ("forehand.hrc.bench.collab", "forehand.hrc.reports.collab_plots"),
        ("forehand.hrc.live.runtime", "forehand.hrc.scenario.shift"),
        ("forehand.hrc.tracks.features", "forehand.hrc.tracks.record"),
        ("forehand.hrc.tracks.evaluate", "forehand.hrc.runtime.specs"),
        ("forehand.hrc.reports.demo", "forehand.cli.main"),
    ],
)
def test_a_reversed_import_fails_even_inside_a_function(module, target):
    reversed_import = Import(module, target, 1, lazy=True)
    assert _against_the_layers([reversed_import]), f"{reversed_import} went unnoticed"


def test_one_module_resolves_forecaster_specs():
    """Only runtime.specs reads a forecaster checkpoint to tell its kind or loads one by spec."""
    holders = sorted(
        _module_name(path)
        for path in PACKAGE.rglob("*.py")
        if any(
            isinstance(node, ast.FunctionDef)
            and node.name in ("is_track_forecaster", "is_video_forecaster", "load_forecaster",
                              "track_checkpoint", "parse_planner")
            for node in ast.walk(ast.parse(path.read_text(encoding="utf-8")))
        )
    )  # fmt: skip
    assert holders == ["forehand.hrc.runtime.specs"]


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
    # a lazy import that keeps torch out of import time, between two layers, is seen as lazy
    assert ("forehand.hrc.runtime.specs", "forehand.hrc.tracks.forecaster", True) in found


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
