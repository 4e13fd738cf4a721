"""rlinf.core: see rlinf/__init__.py for the layers."""
