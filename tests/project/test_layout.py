"""The map and the house agree: the README's layout table has one row for every module of the source and names
no module that is gone, and the tests mirror the package tree, so a module's tests are found from its name.

Tests of ``DIR/NAME.py`` live in ``tests/DIR/test_NAME.py`` or ``tests/DIR/test_NAME_ASPECT.py`` (``DIR`` one of
the source folders: ``optics``, ``renderer``, ``sensor``, ``calibrate``, ``camsim`` and its subpackages); the
suites that cross every module stay apart: ``tests/hostile/`` (bad input of every kind), ``tests/e2e/`` (shipped
scenes end to end), ``tests/project/`` (layering, packaging, this file). Only shared helpers (``conftest.py``,
``*_support.py``) sit in ``tests/`` itself.
"""
from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
SOURCE = ("optics", "renderer", "sensor", "calibrate", "camsim")
APART = ("hostile", "e2e", "project")


def source_modules() -> set[str]:
    """Every module file of the source folders, ``__init__.py`` aside (a package's row is its modules' rows)."""
    return {p.relative_to(ROOT).as_posix() for top in SOURCE for p in (ROOT / top).rglob("*.py")
            if p.name != "__init__.py"}


def layout_rows(readme: str) -> list[str]:
    """The module named in the first cell of each row of the table under ``## Layout``."""
    section = readme.split("\n## Layout\n", 1)[1].split("\n## ", 1)[0]
    rows = [line for line in section.splitlines() if line.startswith("| `")]
    return [re.match(r"\| `([^`]+)`", line).group(1) for line in rows]


def test_the_readme_layout_table_has_one_row_per_module():
    rows = layout_rows((ROOT / "README.md").read_text(encoding="utf-8"))
    modules = source_modules()
    assert len(modules) > 50  # the scan sees the source
    doubled = sorted({r for r in rows if rows.count(r) > 1})
    assert not doubled, f"modules with two rows: {doubled}"
    assert not sorted(modules - set(rows)), f"modules without a row in README.md's layout table: " \
                                             f"{sorted(modules - set(rows))}"
    assert not sorted(set(rows) - modules), f"rows naming no module: {sorted(set(rows) - modules)}"


def _module_names(folder: Path) -> set[str]:
    """The modules of a source folder (a subpackage's tests are in its own mirror folder, not named after it)."""
    return {p.stem for p in folder.glob("*.py") if p.name != "__init__.py"}


def misplaced_tests(tests: Path, root: Path) -> list[str]:
    """Test files that do not follow the module docstring's rule, each with the reason."""
    out = []
    for path in sorted(tests.rglob("*.py")):
        rel = path.relative_to(tests)
        if "__pycache__" in rel.parts:
            continue
        if len(rel.parts) == 1:
            if not (rel.name == "conftest.py" or rel.name.endswith("_support.py")):
                out.append(f"{rel}: only conftest.py and *_support.py sit in tests/ itself")
            continue
        if rel.parts[0] in APART:
            continue
        folder = root.joinpath(*rel.parts[:-1])
        if rel.parts[0] not in SOURCE or not folder.is_dir():
            out.append(f"{rel}: tests/{rel.parent} mirrors no source folder")
            continue
        stem = path.stem.removeprefix("test_")
        if not path.name.startswith("test_") or not any(stem == m or stem.startswith(m + "_")
                                                        for m in _module_names(folder)):
            out.append(f"{rel}: names no module of {folder.relative_to(root)}/ (test_MODULE[_ASPECT].py)")
    return out


def test_every_test_file_is_found_from_its_module():
    assert misplaced_tests(ROOT / "tests", ROOT) == []


def test_the_rule_finds_misplaced_files(tmp_path):
    (tmp_path / "optics").mkdir()
    (tmp_path / "optics" / "lens.py").write_text("")
    tests = tmp_path / "tests"
    for rel in ["conftest.py", "x_support.py", "stray.py", "optics/test_lens.py", "optics/test_lens_ca.py",
                "optics/test_lenses.py", "optics/test_glass.py", "nowhere/test_lens.py", "hostile/test_any.py"]:
        (tests / rel).parent.mkdir(parents=True, exist_ok=True)
        (tests / rel).write_text("")
    found = [line.split(":")[0] for line in misplaced_tests(tests, tmp_path)]
    assert found == ["nowhere/test_lens.py", "optics/test_glass.py", "optics/test_lenses.py", "stray.py"]
