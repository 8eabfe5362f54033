"""Structure rules of the code base, checked by parsing it.

A function longer than :data:`MAX_LINES` lines (its docstring included) must be split into named
steps, or say in its docstring why it is one piece, with the marker :data:`MARKER` followed by the
reason.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("quadruped_dyn", "planners")
MAX_LINES = 80
MARKER = "Kept in one piece:"


def _modules() -> list[Path]:
    return sorted(p for pkg in PACKAGES for p in (ROOT / pkg).rglob("*.py"))


def long_functions(path: Path) -> list[tuple[str, int, str]]:
    """``(qualified name, lines, docstring)`` of every function of a module over MAX_LINES lines."""
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    out: list[tuple[str, int, str]] = []

    def visit(node: ast.AST, prefix: str) -> None:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.FunctionDef | ast.AsyncFunctionDef | ast.ClassDef):
                name = f"{prefix}{child.name}"
                if not isinstance(child, ast.ClassDef):
                    lines = child.end_lineno - child.lineno + 1
                    if lines > MAX_LINES:
                        out.append((name, lines, ast.get_docstring(child) or ""))
                visit(child, name + ".")

    visit(tree, "")
    return out


def test_the_scan_sees_the_packages():
    # the rule below is vacuous if the scan finds nothing: it must see the engine and planners
    mods = _modules()
    assert any(p.name == "robot.py" for p in mods) and any(
        p.parent.name == "planners" for p in mods
    )
    assert len(mods) > 40


def test_long_function_detection_counts_docstring_lines(tmp_path):
    body = "\n".join(f"    x{i} = {i}" for i in range(MAX_LINES - 5))
    # 1 line of signature, 4 of docstring, MAX_LINES - 5 of body: exactly MAX_LINES
    src = f'def short():\n    """Doc.\n\n    More.\n    """\n{body}\n'
    (tmp_path / "m.py").write_text(src)
    assert long_functions(tmp_path / "m.py") == []
    (tmp_path / "m.py").write_text(src + "    y = 0\n")
    assert [(n, k) for n, k, _ in long_functions(tmp_path / "m.py")] == [("short", MAX_LINES + 1)]


def justified(doc: str) -> bool:
    """The docstring has the marker followed by a reason (a sentence of 20 characters or more)."""
    text = " ".join(doc.split())
    at = text.find(MARKER)
    return at >= 0 and len(text[at + len(MARKER) :].split(". ")[0].strip()) >= 20


def test_the_marker_needs_a_reason():
    assert justified(f"Do it.\n\n{MARKER} one loop whose state carries from step to step.")
    assert not justified(f"Do it. {MARKER} long.")
    assert not justified("Do it in one piece.")


@pytest.mark.parametrize("path", _modules(), ids=lambda p: str(p.relative_to(ROOT)))
def test_long_functions_are_split_or_justified(path):
    bad = [
        f"{name} ({lines} lines)" for name, lines, doc in long_functions(path) if not justified(doc)
    ]
    assert not bad, (
        f"{path.relative_to(ROOT)}: functions over {MAX_LINES} lines without '{MARKER} <reason>' "
        f"in their docstring: {', '.join(bad)}; split them into named steps or give the reason"
    )
