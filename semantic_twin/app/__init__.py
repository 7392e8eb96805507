"""The application layer: the command line, the `serve` launch and the demo's text report.

It sits on top of the core (`semantic_twin` without `app/` and `viz/`), the web layer (`api/`) and
the Rerun views (`viz/`); nothing in the core imports it.
"""
