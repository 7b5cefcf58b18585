"""The layers only look down: the import rules of docs/explanation/architecture.md.

Every ``import`` of every module is read from its source (also those inside
functions and under ``TYPE_CHECKING``), so a lazy import cannot hide a
dependency on a layer above.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

pytestmark = pytest.mark.unit

PACKAGE = Path(__file__).resolve().parents[2] / "src" / "ccmpc"

#: modules every layer may import: they import nothing of ccmpc but each other
FOUNDATION = {"ccmpc.errors", "ccmpc.files", "ccmpc.validation"}

#: package -> the ccmpc packages and modules it must not import
FORBIDDEN = {
    # the generic solver: nothing of ccmpc outside itself and the foundation
    "ocp": "everything",
    # the controllers: not the loop that runs them
    "avoidance": ("ccmpc.sim", "ccmpc.sweep", "ccmpc.analysis", "ccmpc.cli"),
    # the analysis reads records and trajectories; the simulation that writes them and
    # the sweep engine import it
    "analysis": ("ccmpc.sim", "ccmpc.sweep", "ccmpc.cli"),
    "estimation": ("ccmpc.sim", "ccmpc.avoidance", "ccmpc.sweep", "ccmpc.analysis"),
    "vehicles": ("ccmpc.sim", "ccmpc.avoidance", "ccmpc.sweep", "ccmpc.analysis"),
    "world": ("ccmpc.sim", "ccmpc.avoidance", "ccmpc.sweep", "ccmpc.analysis"),
    "sim": ("ccmpc.sweep", "ccmpc.cli"),
    "scenarios": ("ccmpc.sim", "ccmpc.sweep", "ccmpc.analysis", "ccmpc.cli"),
    "plants": ("ccmpc.sim", "ccmpc.avoidance", "ccmpc.sweep", "ccmpc.analysis"),
    "sensors": ("ccmpc.sim", "ccmpc.avoidance", "ccmpc.sweep", "ccmpc.analysis"),
}


def _module_name(path: Path, root: Path) -> str:
    parts = path.relative_to(root.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _type_checking_nodes(tree: ast.AST) -> set[int]:
    """ids of the nodes under ``if TYPE_CHECKING:`` (imports that never run)."""
    out: set[int] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.If) and getattr(node.test, "id", None) == "TYPE_CHECKING":
            out.update(id(n) for child in node.body for n in ast.walk(child))
    return out


def _imports(path: Path, root: Path, *, type_only: bool = True) -> set[str]:
    """The absolute names of the ccmpc modules ``path`` imports (relative ones resolved;
    with ``type_only`` False, not those under ``if TYPE_CHECKING:``)."""
    here = _module_name(path, root).split(".")
    if path.name != "__init__.py":
        here = here[:-1]
    names = set()
    tree = ast.parse(path.read_text())
    skipped = set() if type_only else _type_checking_nodes(tree)
    for node in ast.walk(tree):
        if id(node) in skipped:
            continue
        if isinstance(node, ast.Import):
            names.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = here[: len(here) - node.level + 1]
                module = ".".join([*base, node.module] if node.module else base)
            else:
                module = node.module or ""
            names.add(module)
    return {n for n in names if n == "ccmpc" or n.startswith("ccmpc.")}


def _violations(package: str, forbidden, root: Path = PACKAGE) -> list[str]:
    out = []
    for path in sorted((root / package).rglob("*.py")):
        for name in sorted(_imports(path, root)):
            if name in FOUNDATION:
                continue
            if forbidden == "everything":
                bad = not name.startswith(f"ccmpc.{package}")
            else:
                bad = any(name == f or name.startswith(f + ".") for f in forbidden)
            if bad:
                out.append(f"{path.relative_to(root).as_posix()} imports {name}")
    return out


@pytest.mark.parametrize("package", sorted(FORBIDDEN))
def test_package_imports_only_layers_below(package):
    assert _violations(package, FORBIDDEN[package]) == []


def test_foundation_imports_nothing_of_ccmpc_but_itself():
    """At run time: errors.py names the solver's StepInfo for type checkers only."""
    for name in FOUNDATION:
        path = PACKAGE / (name.split(".")[-1] + ".py")
        assert _imports(path, PACKAGE, type_only=False) <= FOUNDATION - {name}, name


def test_the_rules_see_an_import_inside_a_function(tmp_path):
    """The check itself: a lazy import of a layer above is found, relative imports of
    the package itself and of the foundation are not."""
    fake = tmp_path / "ccmpc"
    (fake / "ocp").mkdir(parents=True)
    (fake / "ocp" / "x.py").write_text(
        "def f():\n    from ccmpc.sim.result import load_trajectory\n"
        "    from ..errors import CcmpcError\n    from . import y\n    from ..sim import loop\n"
    )
    assert _violations("ocp", "everything", fake) == [
        "ocp/x.py imports ccmpc.sim",
        "ocp/x.py imports ccmpc.sim.result",
    ]
