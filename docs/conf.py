"""Sphinx configuration of the redres site.

Build (from the checkout's root, with the docs extra installed)::

    .venv/bin/sphinx-build -W --keep-going -b html docs docs/_build/html

The pages are Markdown (MyST); the notebook is rendered from the committed file without
running it (the test suite runs it); the configuration and command references are
generated from the code at build time (``_ext/redres_reference.py``); the API pages come
from the docstrings (autodoc, autosummary).
"""

import sys
from importlib.metadata import version as _version
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent / "_ext"))

project = "redres"
author = "the redres developers"
copyright = "the redres developers, BSD-3-Clause"  # noqa: A001
release = _version("redres")
version = release

extensions = [
    "myst_nb",
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.napoleon",
    "sphinx.ext.mathjax",
    "redres_reference",
]

source_suffix = {".rst": "restructuredtext", ".md": "myst-nb", ".ipynb": "myst-nb"}
root_doc = "index"

# Not pages: data beside the pages (read by the code and the tests), the build, the
# extension, the earlier single-start peer runs (superseded by peers/peers.md).
exclude_patterns = [
    "_build",
    "_ext",
    "_static",
    "**/*.json",
    "peers/compare_*.md",
    # included, each under a title, by explanation/data/*.md
    "peers/peers.md",
    "peers/starts_*.md",
    "diffik_starts/starts.md",
    "reproduce/compare/**",
    "reproduce/starts/**",
    "reproduce/climbs/**",
    "reproduce/conditions/**",
    "reproduce/optimize_*/**",
]

# The notebook is committed without outputs and executed by tests/end_to_end/test_notebooks.py.
nb_execution_mode = "off"
myst_enable_extensions = ["dollarmath", "colon_fence", "deflist"]
myst_heading_anchors = 4

html_theme = "furo"
html_title = f"redres {release}"
html_static_path = ["_static"]
html_css_files = ["redres.css"]  # long code in table cells wraps

autosummary_generate = True
# Each name documented once, in the module that defines it (not where it is re-exported).
autodoc_default_options = {"members": True, "show-inheritance": False, "ignore-module-all": True}
autodoc_typehints = "description"
autodoc_member_order = "bysource"
# pydrake's own types are not in this site (no intersphinx: the build runs offline).
nitpicky = False

# MyST: a relative link to a file that is not a page (a JSON, a PNG, a YAML) becomes a
# download link; one to nothing at all is a warning, and -W makes it an error.
suppress_warnings: list[str] = []


def _skip_nested_config(app, what, name, obj, skip, options):
    """An ingredient's or a task's own ``Config`` (``PoseTask.Config``) is not documented
    as an object of its own: its fields are on the ingredients reference page, and a
    bare ``Config`` in a signature then means the run's configuration alone."""
    if name == "Config" and isinstance(obj, type) and "." in obj.__qualname__:
        return True
    return None


def setup(app):
    app.connect("autodoc-skip-member", _skip_nested_config)
