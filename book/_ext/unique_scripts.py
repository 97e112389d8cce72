"""Sphinx extension: render each page's scripts once.

In the jupyter-book 1.0.4 stack sphinx-thebe registers its inline configuration script twice,
which declares ``const THEBE_JS_URL`` twice and stops the page's JavaScript with a SyntaxError
(the book's browser test reads the console). This drops exact duplicates before rendering.
"""


def _unique_scripts(app, pagename, templatename, context, doctree):
    seen, unique = set(), []
    for script in context.get("script_files", []):
        key = (str(getattr(script, "filename", script) or ""),  # inline scripts: None or ""
               tuple(sorted((k, str(v)) for k, v in getattr(script, "attributes", {}).items())))
        if key not in seen:
            seen.add(key)
            unique.append(script)
    # In place: Sphinx's own handlers (MathJax among them) append to this same list object.
    context["script_files"][:] = unique


def setup(app):
    app.connect("html-page-context", _unique_scripts, priority=900)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
