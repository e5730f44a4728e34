"""The documentation: it builds with warnings as errors (figures, equations, the gallery's
notebooks and the API index generated from the code), every public object has a numpydoc page,
and the pages speak to users.

(Every code block of the pages and every docstring example runs as its own test item: Sybil,
configured in the repository's ``conftest.py``.) The build executes the notebooks and runs
the stock case study (about 6 minutes on two cores): its tests are marked slow, run by CI
after the default suite (``pytest -m slow``).
"""

import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
sys.path.insert(0, str(DOCS))

import apidoc  # noqa: E402


@pytest.fixture(scope="module")
def html(tmp_path_factory):
    out = tmp_path_factory.mktemp("html")
    p = subprocess.run([sys.executable, "-m", "sphinx", "-W", "--keep-going", "-b", "html", "-q",
                        str(DOCS), str(out)], capture_output=True, text=True, timeout=1800)
    assert p.returncode == 0, p.stderr[-20000:] + p.stdout[-5000:]
    return out


@pytest.mark.slow
def test_sphinx_builds_without_warnings(html):
    text = (html / "departures.html").read_text()
    assert "K_{P2Ur}" in text
    assert (html / "_images" / "fig4.png").exists()
    for page in html.rglob("*.html"):
        assert 'class="problematic"' not in page.read_text(), page


@pytest.mark.slow
def test_the_docs_case_study_equals_the_landed_numbers(html):
    """The stock case study the build ran (its report, docs/_generated/case_study.json) has
    every number the landed toolbox printed, to 1e-9 relative (tests/test_landed.py)."""
    import json

    from tests.landed import differences, load

    report = json.loads((DOCS / "_generated" / "case_study.json").read_text())
    diff = differences(load("case-study-rts.json"), report, 1e-9)
    assert not diff, "\n".join(diff)


@pytest.mark.slow
def test_gallery_shows_every_notebook_with_its_figures(html):
    notebooks = sorted(p.stem for p in (ROOT / "notebooks").glob("[0-9][0-9]_*.ipynb"))
    assert len(notebooks) >= 5
    index = (html / "gallery" / "index.html").read_text()
    for name in notebooks:
        page = (html / "gallery" / f"{name}.html").read_text()
        assert f"{name}.html" in index
        # executed at build time: the figures are there, and no cell raised
        assert len(re.findall(r"<img [^>]*src=", page)) >= 1, name
        assert "Traceback" not in page, name
    assert (html / "_downloads").exists() and any((html / "_downloads").rglob("paper-250MW.toml"))


@pytest.mark.slow
def test_every_public_object_has_its_own_page(html):
    objects = apidoc.public_objects()
    assert len(objects) > 150
    for p in objects:
        page = html / "api" / "generated" / f"{p.name}.html"
        assert page.exists(), p.name
    # the names the notebooks use are documented
    for name in ("vsps_toolbox.symbolic.latex", "vsps_toolbox.symbolic.constraints.ROW_NAMES",
                 "vsps_toolbox.symbolic.constraints.VARIABLES",
                 "vsps_toolbox.symbolic.derivation.LIMITS", "vsps_toolbox.symbolic.dfim.ASSUMPTION_TEXT"):
        assert (html / "api" / "generated" / f"{name}.html").exists(), name
    # type hints in the signatures, numpydoc sections rendered
    page = (html / "api" / "generated" / "vsps_toolbox.linear.sweep.sweep.html").read_text()
    assert "UnitParameters" in page and "Parameters" in page and "Returns" in page


@pytest.mark.slow
def test_prose_pages_link_to_the_api_pages(html):
    page = (html / "getting_started.html").read_text()
    target = "vsps_toolbox.EquivalentConstraints"
    assert f"api/generated/{target}.html#{target}.at" in page
    page = (html / "analysis.html").read_text()
    for name in ("vsps_toolbox.linear.load_to_frequency", "vsps_toolbox.linear.loop_margins",
                 "vsps_toolbox.linear.AnalysisPoint"):
        assert f"api/generated/{name}.html#{name}" in page, name


def test_every_public_object_has_a_numpydoc_docstring():
    """Parameters (each documented), Returns, and an Examples section on every public class
    and function; Parameters and Returns on every public method (numpydoc's validator)."""
    assert apidoc.problems() == []


def test_pages_speak_to_users_not_to_the_tracker():
    for page in [*DOCS.glob("*.md"), ROOT / "README.md"]:
        text = page.read_text()
        assert not re.search(r"\bissues? \d+|closing notes?|see the issues", text, re.I), page


def test_every_name_the_notebooks_and_pages_import_is_documented():
    """What a reader copies from a notebook or a page (``from vsps_toolbox.x import y``) has an
    API page (the object is public, whatever path it was imported by)."""
    import importlib
    import json

    documented = {id(p.obj) for p in apidoc.public_objects() if p.kind != "data"}
    documented_data = {p.name.rsplit(".", 1)[1] for p in apidoc.public_objects() if p.kind == "data"}
    sources = [p.read_text() for p in DOCS.glob("*.md")]
    for nb in (ROOT / "notebooks").glob("*.ipynb"):
        sources += ["".join(c["source"]) for c in json.loads(nb.read_text())["cells"]
                    if c["cell_type"] == "code"]
    patterns = [re.compile(r"from (vsps_toolbox[\w.]*) import \(([^)]*)\)"),
                re.compile(r"from (vsps_toolbox[\w.]*) import ([\w ,]+?)\s*(?:#.*)?$", re.MULTILINE)]
    seen = 0
    for text in sources:
        for module, names in (m for p in patterns for m in p.findall(text)):
            mod = importlib.import_module(module)
            for name in (n.strip() for n in names.replace("\n", " ").split(",")):
                if not name:
                    continue
                obj = getattr(mod, name)
                seen += 1
                if isinstance(obj, type) or callable(obj):
                    assert id(obj) in documented, f"{module}.{name}"
                else:
                    assert name in documented_data, f"{module}.{name}"
    assert seen > 40


def test_the_cli_page_gives_every_command_with_every_option():
    """docs/cli.md's synopsis names every command of the parser and, on that command's
    lines, each of its long options (``--units``, the alias of ``--kind``, excepted)."""
    import argparse

    from vsps_toolbox.cli import _parser

    text = (DOCS / "cli.md").read_text()
    synopsis = text[text.index("```text"):text.index("```\n", text.index("```text") + 7)]
    seen = []

    def walk(name, parser):
        subs = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
        if subs:
            for sub, p in subs[0].choices.items():
                walk(f"{name} {sub}", p)
            return
        lines = re.findall(r"^" + re.escape(name) + r"(?:\s.*)?(?:\n {6,}.*)*$", synopsis,
                           re.MULTILINE)
        assert lines, f"{name} has no synopsis line"
        opts = {o for a in parser._actions for o in a.option_strings
                if o.startswith("--") and o not in ("--help", "--units")}
        missing = sorted(o for o in opts if not re.search(re.escape(o) + r"\b", " ".join(lines)))
        assert not missing, f"{name}: {missing}"
        seen.append(name)

    walk("vsps", _parser())
    assert len(seen) >= 11


def _reading_order():
    """The pages in the index's toctrees, in order, with each one's caption."""
    text = (DOCS / "index.md").read_text()
    order, captions = [], {}
    for block in re.findall(r"```\{toctree\}\n(.*?)```", text, re.S):
        caption = re.search(r":caption: (.*)", block).group(1).strip()
        for line in block.splitlines():
            line = line.strip()
            if line and not line.startswith(":"):
                order.append(line)
                captions[line] = caption
    return order, captions


def _doc_links(page: str, text: str) -> list[str]:
    """The pages ``{doc}`` links of ``text`` (on page ``page``) point to, as docnames."""
    import posixpath

    out = []
    for target in re.findall(r"\{doc\}`(?:[^`<]*<)?([^`>]+)>?`", text):
        target = target.removesuffix(".md")
        if not target.startswith("/"):
            target = posixpath.normpath(posixpath.join(posixpath.dirname(page), target))
        out.append(target.lstrip("/"))
    return out


def test_the_path_to_the_method_has_no_forward_reference():
    """From the index through getting started to the method's last page, a page's prose links
    only to itself, to pages before it on the path, to the page right after it, or to the API
    reference; links to what comes later stand in its closing "Where next" section."""
    order, captions = _reading_order()
    last = max(i for i, p in enumerate(order) if captions[p] == "The method")
    path = ["index", *order[:last + 1]]
    assert path[:3] == ["index", "installation", "getting_started"], path
    position = {p: i for i, p in enumerate(["index", *order])}
    forward = []
    for i, page in enumerate(path):
        text = (DOCS / f"{page}.md").read_text()
        text = re.split(r"\n## Where next\n", text)[0]
        text = re.sub(r"```\{toctree\}.*?```", "", text, flags=re.S)
        for target in _doc_links(page, text):
            if target.startswith("api/") or target.startswith(page.rsplit("/", 1)[0] + "/0"):
                continue  # the reference; a gallery page's own notebooks
            if target not in position:
                forward.append(f"{page} -> {target} (not in the index's toctrees)")
            elif position[target] > i + 1:
                forward.append(f"{page} -> {target}")
    assert not forward, "\n".join(forward)
