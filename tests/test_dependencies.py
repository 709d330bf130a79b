"""Every third-party module the package imports is declared in pyproject.toml.

The last round's suite passed only where an undeclared dependency (trimesh) happened
to be installed; this test reads the imports of every module in the distribution
(the core and every mapped folder) and the declared requirements, and maps import
names to distributions with :func:`importlib.metadata.packages_distributions`.
"""

from __future__ import annotations

import ast
import importlib.metadata
import re
import sys
import tomllib
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
SOURCE_FOLDERS = ("gonio_fit", "cli", "viewer", "shaders", "data")


def _normalise(name: str) -> str:
    return re.sub(r"[-_.]+", "-", name).lower()


def _declared() -> set[str]:
    project = tomllib.loads((REPO / "pyproject.toml").read_text())["project"]
    reqs = list(project["dependencies"])
    for extra in project.get("optional-dependencies", {}).values():
        reqs += extra
    return {_normalise(re.match(r"[A-Za-z0-9_.\-]+", r).group(0)) for r in reqs}


def _imported_top_levels() -> dict[str, str]:
    found: dict[str, str] = {}
    for folder in SOURCE_FOLDERS:
        for path in sorted((REPO / folder).rglob("*.py")):
            tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
            for node in ast.walk(tree):
                if isinstance(node, ast.Import):
                    names = [a.name for a in node.names]
                elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                    names = [node.module]
                else:
                    continue
                for name in names:
                    top = name.split(".")[0]
                    found.setdefault(top, f"{path.relative_to(REPO)}:{node.lineno}")
    return found


def test_every_third_party_import_is_declared():
    declared = _declared()
    dists = importlib.metadata.packages_distributions()
    missing = []
    for top, where in sorted(_imported_top_levels().items()):
        if top in sys.stdlib_module_names or top in ("gonio_fit", "__future__"):
            continue
        providers = {_normalise(d) for d in dists.get(top, [])}
        if not providers:
            missing.append(f"{top} ({where}): not installed, so no distribution provides it")
        elif not providers & declared:
            missing.append(f"{top} ({where}): from {sorted(providers)}, not declared")
    assert not missing, "undeclared imports:\n" + "\n".join(missing)


def test_declared_packages_cover_every_source_folder():
    """Each folder with Python files under a mapped root is a listed package."""
    tool = tomllib.loads((REPO / "pyproject.toml").read_text())["tool"]["setuptools"]
    listed = set(tool["packages"])
    mapping = tool["package-dir"]
    for package, folder in mapping.items():
        for init in (REPO / folder).rglob("__init__.py"):
            rel = init.parent.relative_to(REPO / folder)
            name = ".".join([package, *rel.parts]) if rel.parts else package
            assert name in listed, f"{init.parent.relative_to(REPO)} is not in pyproject packages"
