"""Stage 6, the command line (``bipcad morph``, ``verify``, ``info``, ``demo``,
``edit``) and the model files it reads.

One module per command (:mod:`~bipcad.cli.morph`, :mod:`~bipcad.cli.verify` for
``verify``, :mod:`~bipcad.cli.info`, :mod:`~bipcad.cli.demo`,
:mod:`~bipcad.cli.edit`), their arguments in :mod:`~bipcad.cli.parser`, and
:func:`main` (:mod:`~bipcad.cli.program`) running them.
"""
from bipcad.cli.program import main

__all__ = ["main"]
