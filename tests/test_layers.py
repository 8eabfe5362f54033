"""The layer lists of pyproject.toml name every engine-core module (docs/architecture.md).

The engine core is every module of ``quadruped_dyn`` outside the analysis and CLI layers. Two
configurations list it by name: the exhaustive import-linter contract (which lint-imports itself
checks) and mypy's strict section, which nothing else would check: a new core module left out
there would silently be type-checked loosely.
"""

from __future__ import annotations

import tomllib
from pathlib import Path

ROOT = Path(__file__).parents[1]


def _core_modules() -> set[str]:
    pkg = ROOT / "quadruped_dyn"
    names = {"quadruped_dyn"}
    for path in pkg.rglob("*.py"):
        rel = path.relative_to(ROOT).with_suffix("")
        parts = rel.parts[:-1] if rel.name == "__init__" else rel.parts
        if parts[:2] in (("quadruped_dyn", "analysis"), ("quadruped_dyn", "cli")):
            continue
        if len(parts) > 1:
            names.add(".".join(parts[:2]))  # a subpackage counts once (its ``.*`` entry)
    return names


def test_mypy_strict_section_names_every_engine_core_module():
    config = tomllib.loads((ROOT / "pyproject.toml").read_text())
    strict = next(o for o in config["tool"]["mypy"]["overrides"] if o.get("disallow_untyped_defs"))
    listed = {m.removesuffix(".*") for m in strict["module"]}
    assert listed == _core_modules()


def test_import_contract_places_every_engine_core_module():
    config = tomllib.loads((ROOT / "pyproject.toml").read_text())
    contract = next(
        c
        for c in config["tool"]["importlinter"]["contracts"]
        if c.get("containers") == ["quadruped_dyn"]
    )
    core = {"quadruped_dyn." + m.strip() for m in contract["layers"][-1].split(":")}
    assert core | {"quadruped_dyn"} == _core_modules()
