"""Sphinx configuration of the rspm-drake documentation: the API reference from the
docstrings (autodoc, numpydoc-style sections through napoleon), Markdown pages (MyST), the
tutorials and the YAML formats generated at build time (``_ext/rspm_docs.py``).

Build: ``python -m sphinx -W -b html docs docs/_build`` (warnings are errors, and nitpicky:
a cross-reference to an object of the toolkit that does not exist fails the build).
"""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent / "_ext"))

project = "rspm-drake"
extensions = ["sphinx.ext.autodoc", "sphinx.ext.napoleon", "myst_parser", "rspm_docs"]
source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
exclude_patterns = ["_build"]
root_doc = "index"

autodoc_typehints = "none"  # the docstrings give the types, in words and units
autodoc_member_order = "bysource"
autodoc_default_options = {"members": True, "ignore-module-all": True}  # each object once
napoleon_numpy_docstring = True
napoleon_google_docstring = False
napoleon_use_ivar = True
myst_heading_anchors = 3

# Every reference into the toolkit must resolve; names of numpy, Drake, the standard
# library and the other dependencies are not documented here.
nitpicky = True
nitpick_ignore_regex = [
    (r"py:.*", r"(np|numpy|pd|pandas|pydrake|scipy|cvxpy|numba|dask|mujoco|control|yaml)\..*"),
    (r"py:.*", r"(collections|typing|pathlib|os|dataclasses|types|enum|argparse|abc)\..*"),
    (r"py:.*", r"[A-Za-z_]\w*"),  # an undotted name: a builtin, a type in words, a parameter
    (r"py:.*", r"(?![A-Za-z_][\w.]*$).*"),  # not a name: a shape or a phrase of a type field
    (r"py:.*", r".*\._\w+"),  # a private base class
    (r"py:.*", r".*\.$"),  # a word that ends a sentence in a type field
    (r"py:data", r".*"),  # a module constant has no entry (no docstring to document it by)
]
# "more than one target found" (a field name such as kp in several laws' gains): ambiguous,
# not broken; a reference that resolves to nothing still fails.
suppress_warnings = ["ref.python"]
html_theme = "alabaster"
