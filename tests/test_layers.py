"""The package's layers (README "Layout"): every import inside hill_mj goes down, never up.

Bottom to top: physics; engine and outputs (neither imports the other); protocols; limbs; the faces at the
root (reproduce, cli, view). The root's utilities (defaults, progress, _io) may be imported from anywhere;
a layer may import from itself. Imports under ``if TYPE_CHECKING:`` are annotations only and not counted.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "hill_mj"
#: Each layer and the layers it may import from (besides itself and the utilities).
BELOW = {
    "physics": set(),
    "engine": {"physics"},
    "outputs": {"physics"},
    "protocols": {"physics", "engine", "outputs"},
    "limbs": {"physics", "engine", "outputs"},
    "faces": {"physics", "engine", "outputs", "protocols", "limbs"},
}
UTILITIES = {"defaults", "progress", "_io", "__init__"}
FACES = {"reproduce", "cli", "view", "__main__"}


def layer_of(module: str) -> str | None:
    """'hill_mj.engine.model' -> 'engine'; a face -> 'faces'; a utility (or the package) -> None."""
    parts = module.split(".")
    if parts[0] != "hill_mj":
        return None
    if len(parts) == 1 or parts[1] in UTILITIES:
        return None
    if parts[1] in BELOW:
        return parts[1]
    if parts[1] in FACES:
        return "faces"
    return None


def _type_checking_lines(tree: ast.AST) -> set[int]:
    lines = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
            for sub in node.body:
                lines.update(range(sub.lineno, (sub.end_lineno or sub.lineno) + 1))
    return lines


def imports_of(path: Path) -> list[tuple[int, str]]:
    """(line, imported hill_mj module) of every import in the file, module level or not."""
    tree = ast.parse(path.read_text())
    skip = _type_checking_lines(tree)
    out = []
    for node in ast.walk(tree):
        if getattr(node, "lineno", None) in skip:
            continue
        if isinstance(node, ast.Import):
            out += [(node.lineno, a.name) for a in node.names if a.name.startswith("hill_mj")]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0 and node.module.startswith("hill_mj"):
            out.append((node.lineno, node.module))
            out += [(node.lineno, f"{node.module}.{a.name}") for a in node.names
                    if (PACKAGE.parent / f"{node.module}.{a.name}".replace(".", "/")).with_suffix(".py").exists()
                    or (PACKAGE.parent / f"{node.module}.{a.name}".replace(".", "/")).is_dir()]
    return out


MODULES = sorted(p for p in PACKAGE.rglob("*.py") if p.name != "__init__.py" or p.parent != PACKAGE)


@pytest.mark.parametrize("path", MODULES, ids=lambda p: str(p.relative_to(PACKAGE)))
def test_every_import_goes_down_the_layers(path):
    module = "hill_mj." + ".".join(path.relative_to(PACKAGE).with_suffix("").parts)
    own = layer_of(module)
    if own is None:  # a utility or a subpackage's __init__ of no layer
        return
    for line, target in imports_of(path):
        theirs = layer_of(target)
        assert theirs is None or theirs == own or theirs in BELOW[own], \
            f"{path.relative_to(PACKAGE)}:{line} imports {target} ({theirs}) from layer {own}"


def test_the_check_sees_an_upward_import(tmp_path):
    bad = tmp_path / "bad.py"
    bad.write_text("def f():\n    from hill_mj.limbs.convert import convert_muscles\n")
    assert imports_of(bad) == [(2, "hill_mj.limbs.convert")]
    assert layer_of("hill_mj.limbs.convert") == "limbs" and "limbs" not in BELOW["engine"]


def test_every_module_has_a_layer_or_is_named_a_utility_or_face():
    for path in MODULES:
        rel = path.relative_to(PACKAGE)
        if len(rel.parts) == 1:
            assert path.stem in UTILITIES | FACES, f"{rel}: put it in a layer, or name it in UTILITIES or FACES"
        else:
            assert rel.parts[0] in BELOW, f"{rel}: {rel.parts[0]} is not a layer"


def test_the_short_names_from_before_the_folders_are_the_same_modules():
    import subprocess
    import sys

    code = ("import hill_mj.model, hill_mj.engine.model as new; from hill_mj.curves import MillardCurves; "
            "from hill_mj import protocols, curves; import hill_mj.physics.curves as c; "
            "assert hill_mj.model is new and new.__spec__.name == 'hill_mj.engine.model'; "
            "assert curves is c and MillardCurves is c.MillardCurves; "
            "assert protocols.isometric is __import__('hill_mj.protocols.rig').protocols.rig.isometric; print('ok')")
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert result.returncode == 0 and result.stdout.strip() == "ok", result.stderr
