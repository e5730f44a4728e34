"""The documentation builds with warnings as errors (figures and equations generated from the code)."""

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_sphinx_builds_without_warnings(tmp_path):
    p = subprocess.run([sys.executable, "-m", "sphinx", "-W", "--keep-going", "-b", "html", "-q",
                        str(ROOT / "docs"), str(tmp_path / "html")],
                       capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stderr + p.stdout
    html = (tmp_path / "html" / "discrepancies.html").read_text()
    assert "K_{P2Ur}" in html
    assert (tmp_path / "html" / "_images" / "fig4.png").exists()
