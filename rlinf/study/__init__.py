"""rlinf.study: see rlinf/__init__.py for the layers."""
