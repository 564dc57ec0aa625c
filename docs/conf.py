"""Sphinx configuration of the coaxflow documentation site.

Build (README):  pip install -e ".[docs]" && python -m sphinx -W -b html docs docs/_build/html
"""

from __future__ import annotations

import os
import pkgutil
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE / "_ext"))
# Examples and doc pages need no display; the gallery's figures are drawn off-screen.
os.environ.setdefault("MPLBACKEND", "Agg")

import coaxflow  # noqa: E402

project = "coaxflow"
author = "The coaxflow developers"
copyright = "the coaxflow developers"
release = coaxflow.__version__
version = release

extensions = [
    "myst_parser",
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "numpydoc",
    "sphinx.ext.mathjax",
    "sphinx.ext.viewcode",
    "sphinx_copybutton",
    "sphinx_gallery.gen_gallery",
    "coaxflow_schema",
]

source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
root_doc = "index"
templates_path = ["_templates"]
exclude_patterns = ["_build", "guide/_generated", "gallery/GALLERY_HEADER.rst", "**.ipynb_checkpoints",
                    "auto_gallery/*.ipynb", "auto_gallery/*.py", "auto_gallery/*.zip"]

# MyST: the existing Markdown pages link to each other's headings (`matrices.md#errata-...`).
myst_heading_anchors = 4
myst_enable_extensions = ["dollarmath", "colon_fence", "deflist"]
suppress_warnings = ["myst.header"]  # the chapter pages start at ## under a single #

# autodoc / autosummary: one page per public module (docs/api/*.rst list them, tests/test_docs_api.py
# checks that every public module is listed).
autosummary_generate = True
autosummary_imported_members = False
# Packages re-export their submodules' names (``__all__``): their pages document only what they
# define, so every object has one page and cross-references are unambiguous.
autosummary_context = {
    "packages": sorted(m.name for m in pkgutil.walk_packages(coaxflow.__path__, "coaxflow.") if m.ispkg) + ["coaxflow"],
}
autodoc_default_options = {"members": True, "show-inheritance": True, "member-order": "bysource"}
autodoc_typehints = "signature"
autodoc_member_order = "bysource"
autoclass_content = "class"

# Docstrings are numpydoc-form, rendered by numpydoc.  Types stay text (no cross-reference per
# word), and class pages list members through autodoc only.
numpydoc_show_class_members = False
numpydoc_class_members_toctree = False
numpydoc_xref_param_type = False
numpydoc_attributes_as_param_list = True

# No intersphinx: CI has no internet beyond the package index.

html_theme = "pydata_sphinx_theme"
html_title = f"coaxflow {release}"
html_theme_options = {
    "navigation_with_keys": False,
    "show_toc_level": 2,
    "secondary_sidebar_items": ["page-toc"],
}
html_static_path: list[str] = []
html_last_updated_fmt = None

sphinx_gallery_conf = {
    "examples_dirs": "gallery",
    "gallery_dirs": "auto_gallery",
    "filename_pattern": r"/plot_",
    "within_subsection_order": "sphinx_gallery.sorting.FileNameSortKey",
    "download_all_examples": False,
    "abort_on_example_error": True,
    "image_scrapers": ("matplotlib",),
    "matplotlib_animations": False,
    "remove_config_comments": True,
    "show_memory": False,
    "plot_gallery": "True",
    "write_computation_times": True,
}

copybutton_prompt_text = r">>> |\.\.\. |\$ "
copybutton_prompt_is_regexp = True
