"""Sphinx configuration. Figures and derived equations are generated from the code at build time."""

import os
import sys

sys.path.insert(0, os.path.abspath(os.path.dirname(__file__)))

import generate  # noqa: E402

project = "vsps-toolbox"
author = "vsps-toolbox developers"
copyright = "2026, vsps-toolbox developers"
extensions = ["myst_parser", "sphinx.ext.autodoc", "numpydoc", "sphinx.ext.mathjax"]
myst_enable_extensions = ["dollarmath", "amsmath"]
source_suffix = {".md": "markdown", ".rst": "restructuredtext"}
exclude_patterns = ["_build"]
numpydoc_show_class_members = False
numpydoc_class_members_toctree = False
autodoc_member_order = "bysource"
autodoc_typehints = "none"
html_theme = "alabaster"
suppress_warnings = ["myst.header"]

generate.main(os.path.join(os.path.dirname(__file__), "_generated"))
