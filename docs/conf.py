"""Sphinx configuration of spallsim's documentation (``make docs``)."""

import os
import sys

sys.path.insert(0, os.path.abspath(".."))  # the working tree's package, whether or not it is installed
import spallsim  # noqa: E402

project = "spallsim"
author = "spallsim contributors"
copyright = "spallsim contributors, BSD-3-Clause"  # noqa: A001
release = version = spallsim.__version__

templates_path = ["_templates"]
extensions = [
    "myst_parser",
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.mathjax",
    "sphinx.ext.viewcode",
    "numpydoc",
]

source_suffix = {".md": "markdown", ".rst": "restructuredtext"}
root_doc = "index"
exclude_patterns = ["_build"]

# MyST: $...$ and $$...$$ math (dollarmath), $$...$$ (label) equations (amsmath not needed), heading anchors so that
# pages and code can cite "docs/model.md, section 'Contact geometry'" and link to #contact-geometry.
myst_enable_extensions = ["dollarmath", "colon_fence"]
myst_heading_anchors = 3

# API pages: one per public name of spallsim.gen, .datasets, .models and .bench, generated at build time into
# docs/generated/ (git-ignored); the packages' __all__ lists what is public.
autosummary_generate = True
autosummary_ignore_module_all = False
autosummary_imported_members = True
autodoc_default_options = {"show-inheritance": True}
autodoc_typehints = "none"  # the numpy-style docstrings name the types
numpydoc_show_class_members = False  # autosummary lists them; numpydoc's own tables would repeat them
numpydoc_class_members_toctree = False

html_theme = "alabaster"
html_static_path = ["_static"]  # alabaster loads _static/custom.css
html_title = f"spallsim {release}"
html_theme_options = {"description": "Synthetic vibration of defective rolling-element bearings",
                      "page_width": "1100px", "sidebar_width": "240px"}


def _skip_foreign_methods(app, what, name, obj, skip, options):
    """Leave out methods a base class from another package adds to a spallsim class: scikit-learn's generated
    ``set_*_request`` methods, whose docstrings cite scikit-learn's own glossary and labels."""
    module = getattr(obj, "__module__", None)
    if what == "class" and callable(obj) and isinstance(module, str) and not module.startswith("spallsim"):
        return True
    return None


def _drop_object_base(app, name, obj, options, bases):
    """Name a class's bases only where it has some besides ``object``."""
    bases[:] = [b for b in bases if b is not object]


def setup(app):
    app.connect("autodoc-skip-member", _skip_foreign_methods)
    app.connect("autodoc-process-bases", _drop_object_base)
