"""Sphinx configuration of the sb3-hfql docs: ``make docs`` builds them into docs/_build/html.

The API pages are autodoc'd from the docstrings of the installed package (``make install``
installs it editable), so the docs describe the code in this checkout. Only Sphinx's own
extensions are used, plus docs/_ext/gymnasium_docstrings.py, which renders the environments'
Gymnasium-style Markdown docstrings.
"""

import inspect
import sys
from pathlib import Path

from sb3_hfql.version import __version__

sys.path.insert(0, str(Path(__file__).parent / "_ext"))

project = "sb3-hfql"
author = "The sb3-hfql developers"
copyright = "2026, The sb3-hfql developers"  # noqa: A001
version = __version__
release = __version__

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.viewcode",
    "gymnasium_docstrings",
]

root_doc = "index"
source_suffix = {".rst": "restructuredtext"}
# docs/demo holds the output of `python -m sb3_hfql.demo` (images the pages show), not sources.
exclude_patterns = ["_build", "demo", "Thumbs.db", ".DS_Store"]

autodoc_member_order = "bysource"
autodoc_typehints = "description"
autodoc_typehints_description_target = "documented"
autodoc_preserve_defaults = True
# A method that overrides torch's or SB3's without a docstring of its own shows none.
autodoc_inherit_docstrings = False

html_theme = "alabaster"
html_title = f"sb3-hfql {release}"
html_theme_options = {
    "description": "Hierarchical Fuzzy Q-Learning for Stable-Baselines3",
    "extra_nav_links": {"Repository": "https://github.com/sb3-hfql/sb3-hfql"},
    "fixed_sidebar": True,
    # Wide enough for the examples' 110-character lines.
    "page_width": "1280px",
    "sidebar_width": "240px",
    "body_max_width": "none",
}


def _drop_type_docstring(app, what, name, obj, options, lines):
    """A constant without a doc comment would show its type's docstring (dict's, int's): drop it."""
    if what == "data" and "\n".join(lines).strip() == inspect.cleandoc(type(obj).__doc__ or ""):
        lines.clear()


def setup(app):
    app.connect("autodoc-process-docstring", _drop_type_docstring)
