"""The folder tree is the architecture: each layer imports only the layers below it."""

import ast
from pathlib import Path

import pivotplan

#: Layers from the bottom up. A module may import its own layer and those before it.
LAYERS = [
    "base",
    "geometry",
    "robots",
    "objects",
    "model",
    "plans",
    "planning",
    "execute",
    "judges",
    "show",
    "study",
    "cli",
    "top",
]
PACKAGE = Path(pivotplan.__file__).parent


def _layer(module: str) -> str:
    """Layer of a module named relative to the package (``model.mesh``, ``errors``)."""
    head = module.split(".")[0]
    if head in ("errors", "_files", "_slow", "_text", "_version"):
        return "base"
    if head in ("__init__", "__main__"):
        return "top"
    return head


def _imports(path: Path):
    """(imported module relative to the package, line) for every import of pivotplan in a file."""
    here = path.relative_to(PACKAGE).with_suffix("").parts
    pkg = here[:-1]
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = pkg[: len(pkg) - node.level + 1]
                parts = [*base, *(node.module.split(".") if node.module else [])]
                names = [parts] if node.module else [[*parts, a.name] for a in node.names]
            elif node.module and node.module.split(".")[0] == "pivotplan":
                names = [node.module.split(".")[1:]]
            else:
                continue
            for n in names:
                if n:
                    yield ".".join(n), node.lineno
        elif isinstance(node, ast.Import):
            for a in node.names:
                if a.name.startswith("pivotplan."):
                    yield a.name.split(".", 1)[1], node.lineno


def test_every_module_belongs_to_a_layer():
    for path in PACKAGE.rglob("*.py"):
        assert _layer(".".join(path.relative_to(PACKAGE).with_suffix("").parts)) in LAYERS, path


def test_imports_run_one_way_down():
    wrong = []
    for path in sorted(PACKAGE.rglob("*.py")):
        own = _layer(".".join(path.relative_to(PACKAGE).with_suffix("").parts))
        for target, line in _imports(path):
            if LAYERS.index(_layer(target)) > LAYERS.index(own):
                wrong.append(
                    f"{path.relative_to(PACKAGE)}:{line} ({own}) imports {target} ({_layer(target)})"
                )
    assert not wrong, "\n".join(wrong)


def test_the_lower_layers_never_load_the_heavy_optional_libraries():
    import subprocess
    import sys

    code = (
        "import sys, pivotplan.plans.planfile, pivotplan.plans.problem;"
        "bad = [m for m in ('trimesh', 'scipy', 'numba', 'fcl', 'mujoco', 'matplotlib') if m in sys.modules];"
        "assert not bad, bad"
    )
    subprocess.run([sys.executable, "-c", code], check=True)
