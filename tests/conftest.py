"""Shared test configuration.

The tests must not write into the working directory: Hypothesis keeps no
example database, and its other cache (constants found in the source) goes to
a temporary folder instead of ``./.hypothesis``.
"""
import atexit
import shutil
import tempfile

from hypothesis import HealthCheck, settings
from hypothesis.configuration import set_hypothesis_home_dir

_home = tempfile.mkdtemp(prefix="bipcad-hypothesis-")
set_hypothesis_home_dir(_home)
atexit.register(shutil.rmtree, _home, ignore_errors=True)

settings.register_profile(
    "bipcad",
    database=None,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow],
)
settings.load_profile("bipcad")
