"""Shared test configuration.

The tests must not write into the working directory: Hypothesis keeps no
example database, and its other cache (constants found in the source) goes to
a temporary folder instead of ``./.hypothesis``.
"""
import atexit
import os
import shutil
import tempfile

from hypothesis import HealthCheck, settings
from hypothesis.configuration import set_hypothesis_home_dir

_home = tempfile.mkdtemp(prefix="bipcad-hypothesis-")
set_hypothesis_home_dir(_home)
atexit.register(shutil.rmtree, _home, ignore_errors=True)

# The same examples on every run (CI must not go red on a new random draw); set
# BIPCAD_EXPLORE=1 to draw fresh examples, e.g. BIPCAD_EXPLORE=1 .venv/bin/python -m pytest -q
settings.register_profile(
    "bipcad",
    database=None,
    deadline=None,
    derandomize=not os.environ.get("BIPCAD_EXPLORE"),
    suppress_health_check=[HealthCheck.too_slow],
)
settings.load_profile("bipcad")


def pytest_configure(config):
    # the CAD hosts a test needs (tests/_hosts.py): .ci/hosts runs each host's tests in an environment
    # of that host alone, deselecting the other's with -m; the pinned environment runs them all
    config.addinivalue_line("markers", "build123d: needs build123d (and the build123d plugin)")
    config.addinivalue_line("markers", "cadquery: needs CadQuery (and the CadQuery plugin)")
