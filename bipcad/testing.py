"""Regression checks for a design's CI: a frame against an exact Minkowski reference.

The public home of :func:`assert_matches_minkowski` and
:func:`check_against_minkowski` (defined in :mod:`bipcad.verify.regression`,
documented there with an example test file)::

    from bipcad.testing import assert_matches_minkowski
"""
from bipcad.verify.regression import ENGINES, assert_matches_minkowski, check_against_minkowski

__all__ = ["assert_matches_minkowski", "check_against_minkowski", "ENGINES"]
