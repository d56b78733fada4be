"""Shared test configuration.

Hypothesis keeps no example database: the tests must not write into the
working directory (the ``.hypothesis`` folder it would create there).
"""
from hypothesis import HealthCheck, settings

settings.register_profile(
    "bipcad",
    database=None,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow],
)
settings.load_profile("bipcad")
