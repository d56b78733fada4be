"""Exceptions raised for a user's mistakes (bad meshes, bad parameters)."""


class BipcadError(ValueError):
    """Base class: a problem with what the caller gave us, explained in words."""


class InvalidPolyhedron(BipcadError):
    """A mesh is not the boundary of a solid: open, non-manifold, flat, ..."""


class InvalidParameter(BipcadError):
    """A parameter (t, degree, knots, basis name...) is out of range or unknown."""
