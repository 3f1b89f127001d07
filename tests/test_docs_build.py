"""The documentation builds: ``mkdocs build --strict`` over docs/ (mkdocs.yml), and the README stays short.

mkdocs is a pinned dependency (requirements.txt), so a missing mkdocs fails this test
rather than skipping it. --strict turns mkdocs.yml's validation warnings (a dangling
link or anchor, a page left out of the nav, an absolute link) into a failed build.
"""

import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"


def test_mkdocs_is_installed():
    import mkdocs  # noqa: F401  (fails, not skips: CI installs it through requirements.txt)


def test_mkdocs_build_strict_succeeds(tmp_path):
    site = tmp_path / "site"
    proc = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir", str(site)],
                          cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, f"mkdocs build --strict failed:\n{proc.stdout}\n{proc.stderr}"
    assert (site / "index.html").is_file()
    assert (site / "reference" / "contracts" / "index.html").is_file()


def test_readme_is_short_and_self_contained():
    text = README.read_text(encoding="utf-8")
    assert len(text.splitlines()) <= 200, f"README.md has {len(text.splitlines())} lines (at most 200)"
    assert "../shared" not in text, "README.md points into ../shared, which a clone does not have"
    assert "scripts/test.sh --fast" in text and "scripts/demo.sh" in text


def test_readme_links_into_docs_resolve():
    """Every relative link of the README (GitHub renders it, mkdocs does not) names a file that exists."""
    for target in re.findall(r"\]\(([^)#\s]+)(?:#[^)]*)?\)", README.read_text(encoding="utf-8")):
        if "://" in target:
            continue
        assert (ROOT / target).exists(), f"README.md links to {target}, which does not exist"


def test_every_docs_page_is_in_the_nav():
    """mkdocs warns of a page outside the nav (strict fails); this names it without a build."""
    nav = (ROOT / "mkdocs.yml").read_text(encoding="utf-8")
    for page in sorted((ROOT / "docs").rglob("*.md")):
        rel = page.relative_to(ROOT / "docs").as_posix()
        assert f" {rel}" in nav, f"docs/{rel} is not in mkdocs.yml's nav"
