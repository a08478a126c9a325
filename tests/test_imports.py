"""Imports go one way: a module imports only from its own package or from packages below it.

Every import is read, those inside functions included (``ast.walk``), so a lazy import cannot climb back up
unseen. The layers, lowest first, are :data:`LAYERS`; docs/architecture.md draws the same order.
"""

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

# Lowest first. ``glasstwin`` is the package's __init__ (it sets the GL backend and names the Gymnasium id).
LAYERS = (
    "glasstwin", "errors", "io", "recipe", "scene", "motion", "bending", "twin", "policies", "engines", "envs",
    "metrics", "review", "runs", "training", "cli", "__main__",
)  # fmt: skip

# The upward imports still in the code, each with why it is there; the list may only shrink.
KNOWN_UPWARD = {}


def _package(module: str) -> str:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else "glasstwin"


def upward_imports() -> dict[tuple[str, str], list[str]]:
    out: dict[tuple[str, str], list[str]] = {}
    rank = {name: i for i, name in enumerate(LAYERS)}
    for path in sorted((ROOT / "glasstwin").rglob("*.py")):
        rel = path.relative_to(ROOT).with_suffix("")
        src = _package(".".join(rel.parts).removesuffix(".__init__"))
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                names = [node.module]
            elif isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            else:
                continue
            for name in names:
                if not name.startswith("glasstwin"):
                    continue
                dst = _package(name)
                assert dst in rank, f"{rel}: package {dst} is not in LAYERS"
                assert src in rank, f"{rel}: package {src} is not in LAYERS"
                if rank[dst] > rank[src]:
                    out.setdefault((src, dst), []).append(f"{rel}:{node.lineno}")
    return out


def test_no_import_climbs_back_up():
    found = upward_imports()
    assert not found, f"imports that climb back up (LAYERS in {Path(__file__).name}): {found}"


def test_no_relative_imports_hide_a_layer():
    for path in (ROOT / "glasstwin").rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            assert not (isinstance(node, ast.ImportFrom) and node.level > 0), f"{path}: relative import"


def test_no_module_is_longer_than_450_lines():
    long = {
        str(p.relative_to(ROOT)): n
        for p in (ROOT / "glasstwin").rglob("*.py")
        if (n := len(p.read_text(encoding="utf-8").splitlines())) > 450
    }
    assert not long, long
