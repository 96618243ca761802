"""The import graph follows the house plan: perception <- manipulation <- sim, and inference
never imports training code. Every import counts, at the top of a module or inside a function.
There are no exceptions: the benchmark's episodes draw their commands from hand-written
phrasings (``sim/episodes/commands.py``), not from the training query sampler.
"""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).parents[2]
PACKAGES = ("perception", "manipulation", "sim")
ALLOWED: frozenset[tuple[str, str]] = frozenset()


def module_name(path: Path, root: Path) -> str:
    parts = list(path.relative_to(root).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def imports_of(path: Path, module: str) -> set[str]:
    """Every module a file imports (absolute, relative imports resolved); ``from a import b``
    counts as ``a``, and as ``a.b`` where ``b`` is itself a module of ours (a package import
    such as ``from perception import training``)."""
    out = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                keep = len(module.split(".")) - node.level + (path.name == "__init__.py")
                base = ".".join([*module.split(".")[:keep], *([base] if base else [])])
            out.add(base)
            for a in node.names:
                sub = ROOT.joinpath(*f"{base}.{a.name}".split("."))
                if sub.is_dir() or sub.with_suffix(".py").is_file():
                    out.add(f"{base}.{a.name}")
    return out


def violations(root: Path, allowed=frozenset()) -> list[str]:
    """Wrong-way imports under ``root``: perception importing manipulation or sim,
    manipulation importing sim, anything outside perception/training importing it."""
    bad = []
    for pkg in PACKAGES:
        for path in sorted((root / pkg).rglob("*.py")):
            mod = module_name(path, root)
            for imp in sorted(imports_of(path, mod)):
                top = imp.split(".")[0]
                why = None
                if mod.startswith("perception") and top in ("manipulation", "sim"):
                    why = "perception imports a layer above it"
                elif mod.startswith("manipulation") and top == "sim":
                    why = "manipulation imports sim"
                elif imp.startswith("perception.training") and not mod.startswith(
                    "perception.training"
                ):
                    why = "training code imported outside perception/training"
                if why and (mod, imp) not in allowed:
                    bad.append(f"{mod} -> {imp}: {why}")
    return bad


def test_the_project_imports_only_the_right_way():
    assert violations(ROOT, ALLOWED) == []


def test_a_wrong_way_import_is_caught(tmp_path):
    for pkg in PACKAGES:
        (tmp_path / pkg).mkdir()
        (tmp_path / pkg / "__init__.py").write_text("")
    (tmp_path / "perception" / "localizer.py").write_text(
        "def f():\n    from perception.training.calibrate import x\n"
    )
    (tmp_path / "perception" / "result.py").write_text("from sim.world import World\n")
    (tmp_path / "manipulation" / "pick.py").write_text("import sim.backend\n")
    (tmp_path / "sim" / "episode.py").write_text("from perception.localizer import Localizer\n")
    bad = violations(tmp_path)
    assert any("perception.localizer -> perception.training.calibrate" in b for b in bad)
    assert any("perception.result -> sim.world" in b for b in bad)
    assert any("manipulation.pick -> sim.backend" in b for b in bad)
    assert not any(b.startswith("sim.episode ") for b in bad)  # sim may import perception


def test_every_command_is_a_thin_cli_module():
    """The rule for commands (sim/cli/__init__.py): each subcommand is a module of a ``cli``
    package in its layer, with add_arguments and run, and defines no library code beside them
    (no public functions or classes but those two)."""
    import importlib
    import inspect

    from sim.cli import SUBCOMMANDS

    for name, (module, _) in SUBCOMMANDS.items():
        parts = module.split(".")
        assert parts[-2] == "cli" and parts[0] in PACKAGES, (name, module)
        mod = importlib.import_module(module)
        own = {
            n
            for n, obj in vars(mod).items()
            if (inspect.isfunction(obj) or inspect.isclass(obj)) and obj.__module__ == module
        }
        assert {"add_arguments", "run"} <= own, (name, own)
        public = {n for n in own if not n.startswith("_")} - {
            "add_arguments",
            "run",
            "build_localizer",
            "connect",
            "interactive",
            "confirm",
        }  # robot: the seams its tests replace
        assert not public, (name, sorted(public))
