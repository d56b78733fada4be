"""``python -m bipcad.cli`` is the ``bipcad`` command."""
import sys

from bipcad.cli.commands import main

sys.exit(main())
