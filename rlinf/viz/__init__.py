"""rlinf.viz: see rlinf/__init__.py for the layers."""
