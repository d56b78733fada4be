"""Stage 6, the command line (``bipcad morph``, ``verify``, ``demo``,
``edit``) and the model files it reads."""
from bipcad.cli.commands import main

__all__ = ["main"]
