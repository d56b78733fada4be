"""A user's own time basis for the exporter tests: not a Bernstein or BSpline (nor a subclass),
only the :class:`bipcad.Basis` protocol."""
from __future__ import annotations

import numpy as np

from bipcad import bernstein
from bipcad.core.bases import Span


class Squared:
    """Bezier weights at ``t**2``: unit-sum and non-negative on [0, 1], and declared not
    polynomial (``degree_on`` None), so every exporter must sample them."""

    def weights(self, t, n_controls):
        return bernstein(np.asarray(t, dtype=float) ** 2, n_controls - 1)

    def spans(self, n_controls):
        return [Span(0.0, 1.0, tuple(range(n_controls)))]

    def domain(self, n_controls):
        return 0.0, 1.0

    def degree_on(self, span):
        return None

    def describe(self):
        return {"name": "squared"}
