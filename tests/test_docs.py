"""The documentation: the design document is in the repository and cited
as docs/design.md, the README's picture exists, the API reference builds
without warnings."""

import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _sources():
    for folder in ("python", "rust", "benches", "tests", "examples"):
        for p in (ROOT / folder).rglob("*"):
            if p.suffix in (".py", ".rs") and p.is_file():
                yield p
    yield ROOT / "README.md"


def test_design_document_is_in_the_repository_and_cited_by_path():
    design = (ROOT / "docs" / "design.md").read_text()
    assert "## 9. Where to extend" in design and "../" + "shared" not in design
    sections = set(re.findall(r"^## (\d+)\.", design, re.M))
    for p in _sources():
        text = p.read_text(errors="replace")
        old, outside = "DESIGN" + " §", "../" + "shared"  # spelt so that this file does not match
        assert old not in text and outside not in text, p
        for n in re.findall(r"docs/design\.md §(\d+)", text):
            assert n in sections, f"{p} cites docs/design.md §{n}, which does not exist"


def test_readme_picture_and_license():
    readme = (ROOT / "README.md").read_text()
    for img in re.findall(r"\]\((docs/[^)]+\.png)\)", readme):
        assert (ROOT / img).exists(), img
    assert "MIT License" in (ROOT / "LICENSE").read_text()


def test_api_reference_builds_without_warnings(tmp_path):
    pytest.importorskip("mkdocstrings_handlers.python", reason="pip install '.[docs]' to build the reference")
    exe = shutil.which("mkdocs")
    cmd = [exe] if exe else [sys.executable, "-m", "mkdocs"]
    r = subprocess.run(cmd + ["build", "--strict", "-q", "-d", str(tmp_path / "site")], cwd=ROOT,
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    assert (tmp_path / "site" / "api" / "archives" / "index.html").exists()
