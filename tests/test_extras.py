"""Every install extra brings what the installation page says: the page's table names each
extra of pyproject.toml with each of its packages, and (marked slow) a fresh virtual
environment per extra installs it and imports those packages."""

import re
import subprocess
import sys
import tomllib
import venv
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent

#: What each extra lets a user import (module names), as the installation page promises.
IMPORTS = {
    "docs": ["sphinx", "numpydoc", "myst_parser", "myst_nb", "pydata_sphinx_theme",
             "sphinx_copybutton", "ipykernel", "andes", "clarabel"],
    "notebooks": ["jupyterlab", "ipykernel", "nbformat", "andes", "clarabel", "myst_nb"],
    "grid": ["andes"],
    "cluster": ["distributed"],
    "bench": ["do_mpc", "daqp"],
}


def _extras() -> dict[str, list[str]]:
    return tomllib.loads((ROOT / "pyproject.toml").read_text())["project"][
        "optional-dependencies"]


def _name(req: str) -> str:
    return re.match(r"[A-Za-z0-9_.\-]+", req).group(0).lower().replace("_", "-")


def _row(extra: str) -> str:
    text = (ROOT / "docs" / "installation.md").read_text()
    m = re.search(r"^\| `" + re.escape(extra) + r"` \|(.*)$", text, re.MULTILINE)
    assert m, f"the installation page has no row for the extra {extra!r}"
    return m.group(1).lower()


def test_the_installation_page_lists_every_extra_with_its_packages():
    extras = _extras()
    assert set(IMPORTS) <= set(extras)
    for extra, reqs in extras.items():
        row = _row(extra).split("|")[0]
        for req in reqs:
            name = _name(req)
            if name == "vsps-toolbox":  # an extra of ours: named by its extra
                inner = re.search(r"\[(\w+)\]", req).group(1)
                assert f"`{inner}`" in row or f"[{inner}]" in row, (extra, req)
                continue
            assert name in row, f"{extra}: {name} is not on the installation page"


def test_the_notebooks_import_nothing_the_notebooks_extra_lacks():
    """Third-party imports of the notebooks are core dependencies or in the notebooks (and
    docs) extra."""
    import json

    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    core = {_name(r) for r in project["dependencies"]}
    dist = {"control": "control", "casadi": "casadi", "numpy": "numpy", "scipy": "scipy",
            "pandas": "pandas", "matplotlib": "matplotlib", "sympy": "sympy",
            "andes": "andes", "clarabel": "clarabel", "IPython": "ipykernel",
            "myst_nb": "myst-nb"}
    stdlib = set(sys.stdlib_module_names) | {"vsps_toolbox"}
    for nb in sorted((ROOT / "notebooks").glob("*.ipynb")):
        src = "\n".join("".join(c["source"]) for c in json.loads(nb.read_text())["cells"]
                        if c["cell_type"] == "code")
        for mod in set(re.findall(r"^\s*(?:from|import)\s+(\w+)", src, re.MULTILINE)) - stdlib:
            name = dist.get(mod, mod)
            for extra in ("notebooks", "docs"):
                have = core | {_name(r) for r in _extras()[extra]}
                assert name in have, f"{nb.name} imports {mod}: not in the {extra} extra"


@pytest.mark.slow
@pytest.mark.parametrize("extra", sorted(IMPORTS))
def test_a_fresh_environment_per_extra_imports_what_the_page_says(extra, tmp_path):
    env = tmp_path / "venv"
    venv.create(env, with_pip=True)
    py = env / "bin" / "python"
    subprocess.run([str(py), "-m", "pip", "install", "-q", "-e", f"{ROOT}[{extra}]"],
                   check=True, timeout=1500, capture_output=True)
    code = "; ".join(f"import {m}" for m in IMPORTS[extra]) + "; import vsps_toolbox"
    proc = subprocess.run([str(py), "-c", code], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
