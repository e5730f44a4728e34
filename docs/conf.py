"""Sphinx configuration. Figures, derived equations, the gallery's notebooks (executed at build
time) and the API reference's index are generated from the code at build time."""

import os
import re
import shutil
import sys

HERE = os.path.abspath(os.path.dirname(__file__))
sys.path.insert(0, HERE)

import apidoc  # noqa: E402
import facts  # noqa: E402
import generate  # noqa: E402

import vsps_toolbox  # noqa: E402

project = "vsps-toolbox"
author = "vsps-toolbox developers"
copyright = "2026, vsps-toolbox developers"
release = version = vsps_toolbox.__version__
REPOSITORY = "https://github.com/vsps-toolbox/vsps-toolbox"

extensions = ["myst_nb", "sphinx.ext.autodoc", "sphinx.ext.autosummary", "numpydoc",
              "sphinx.ext.mathjax", "sphinx.ext.viewcode", "sphinx_copybutton"]
myst_enable_extensions = ["dollarmath", "amsmath", "colon_fence", "substitution"]
# every measured figure of the prose, from its record: {{ NAME }} (docs/facts.py)
myst_substitutions = facts.values()
# .rst first: autosummary writes its pages with the first suffix
source_suffix = {".rst": "restructuredtext", ".md": "myst-nb", ".ipynb": "myst-nb"}
exclude_patterns = ["_build", "jupyter_execute", "**.ipynb_checkpoints", "facts"]
templates_path = ["_templates"]

# API reference: one page per public object (autosummary), numpydoc sections, type hints in
# the signatures.
autosummary_generate = True
autosummary_imported_members = True
numpydoc_show_class_members = False
numpydoc_class_members_toctree = False
numpydoc_xref_param_type = False
autodoc_member_order = "bysource"
autodoc_typehints = "signature"
autodoc_typehints_format = "short"

# The gallery: the notebooks, executed at every build (an error in a cell fails the build).
nb_execution_mode = "force"
nb_execution_timeout = 900
nb_execution_raise_on_error = True
nb_execution_show_tb = True
nb_merge_streams = True

html_theme = "pydata_sphinx_theme"
html_title = f"vsps-toolbox {release}"
html_static_path = ["_static"]
html_css_files = ["custom.css"]
html_theme_options = {
    "github_url": REPOSITORY,
    "icon_links": [{"name": "Issues", "url": f"{REPOSITORY}/issues",
                    "icon": "fa-solid fa-bug", "type": "fontawesome"}],
    "navigation_with_keys": False,
    "show_toc_level": 2,
    "secondary_sidebar_items": ["page-toc", "sourcelink"],
    "footer_start": ["copyright"],
}
html_show_sourcelink = True
copybutton_prompt_text = r">>> |\.\.\. |\$ "
copybutton_prompt_is_regexp = True


def _copy_notebooks() -> None:
    """The gallery shows the repository's notebooks (copied, not moved: they stay runnable
    from ``notebooks/``)."""
    src, dst = os.path.join(HERE, "..", "notebooks"), os.path.join(HERE, "gallery")
    for name in os.listdir(dst):  # a renamed or removed notebook's old copy
        if name.endswith(".ipynb") and not os.path.exists(os.path.join(src, name)):
            os.remove(os.path.join(dst, name))
    for name in sorted(os.listdir(src)):
        if re.match(r"\d\d_.*\.ipynb$", name):
            shutil.copyfile(os.path.join(src, name), os.path.join(dst, name))


def _link_literals(app, doctree) -> None:
    """Inline code that names a public object (``linearize(plant)``, ``Plant``,
    ``vsps_toolbox.linear.sweep``) links to its API page."""
    from docutils import nodes
    from sphinx import addnodes

    for node in list(doctree.findall(nodes.literal)):
        if isinstance(node.parent, (nodes.reference, addnodes.pending_xref, nodes.literal_block)):
            continue
        m = re.match(r"^([A-Za-z_][\w.]*)(\(.*\))?$", node.astext())
        target = m and _TARGETS.get(m.group(1))
        if m and not target and "." in m.group(1):  # Class.method: the method on the class page
            head, rest = m.group(1).split(".", 1)
            target = _TARGETS.get(head) and f"{_TARGETS[head]}.{rest}"
        if not target:
            continue
        ref = addnodes.pending_xref("", refdomain="py", reftype="obj", reftarget=target,
                                    refexplicit=True, refwarn=False)
        node.replace_self(ref)
        ref += node


_TARGETS = apidoc.link_targets()


def setup(app):
    app.connect("doctree-read", _link_literals)


generate.main(os.path.join(HERE, "_generated"))
_copy_notebooks()
shutil.rmtree(os.path.join(HERE, "api", "generated"), ignore_errors=True)  # no stale pages
apidoc.write_index(os.path.join(HERE, "api", "index.rst"))
