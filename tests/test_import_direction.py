"""Imports flow one way: experiments -> envs -> {ecosystem, negotiation} -> {agents, modules}
-> evolution -> common (docs/ARCHITECTURE.md). A package may import only itself and the
packages below it; ``common`` (plain value checks) imports no robosphere package."""

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
ALLOWED = {
    "common": {"common"},
    "evolution": {"evolution", "common"},
    "agents": {"agents", "evolution", "common"},
    "modules": {"modules", "evolution", "common"},
    "negotiation": {"negotiation", "agents", "evolution", "common"},
    "ecosystem": {"ecosystem", "agents", "modules", "evolution", "common"},
    "envs": {"envs", "ecosystem", "negotiation", "agents", "modules", "evolution", "common"},
}
PACKAGES = set(ALLOWED) | {"experiments"}


def _imported_packages(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(), filename=str(path))
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names = [node.module]
        else:
            continue
        found |= {n.split(".")[0] for n in names if n.split(".")[0] in PACKAGES}
    return found


@pytest.mark.parametrize("package", sorted(ALLOWED))
def test_package_imports_only_downwards(package):
    bad = {}
    for path in sorted((ROOT / package).rglob("*.py")):
        wrong = _imported_packages(path) - ALLOWED[package]
        if wrong:
            bad[str(path.relative_to(ROOT))] = sorted(wrong)
    assert not bad, f"imports against the layer order: {bad}"
