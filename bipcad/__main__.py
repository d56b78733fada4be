"""``python -m bipcad`` is the ``bipcad`` command."""
import sys

from bipcad.cli.commands import main

sys.exit(main())
