"""The documentation site: the user guide, the executed gallery and the references generated
from the code.  Build: ``pip install -e ".[docs]"`` then ``sphinx-build -W -b html docs
docs/_build/html`` (warnings are errors)."""

project = "beltlab"
author = "the beltlab developers"
extensions = ["myst_nb", "sphinx.ext.autodoc", "sphinx.ext.napoleon"]
html_theme = "pydata_sphinx_theme"
html_title = "beltlab"
html_theme_options = {"navigation_depth": 2, "show_toc_level": 2}
exclude_patterns = ["_build", "examples", "images", "jupyter_execute"]
myst_heading_anchors = 3  # the pages link to their own sections by their titles
nb_execution_mode = "force"  # every gallery page runs at each build
nb_execution_timeout = 300
nb_execution_raise_on_error = True
nb_merge_streams = True
autodoc_typehints = "none"
napoleon_numpy_docstring = True
# A link to a repository file outside docs/ (a case file, a test) is a plain link, checked by
# tests/test_doc_links.py; the architecture diagram is mermaid text, shown as code.
suppress_warnings = ["myst.xref_missing", "misc.highlighting_failure"]
