"""``python -m bipcad`` is the ``bipcad`` command."""
import sys

from bipcad.cli import main

sys.exit(main())
