"""``python -m bipcad.cli`` is the ``bipcad`` command."""
import sys

from bipcad.cli import main

sys.exit(main())
