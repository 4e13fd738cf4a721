"""The command line, ``python -m rlinf COMMAND`` (or ``rlinf COMMAND``): one module per command group."""

from rlinf.cli.main import main

__all__ = ["main"]
