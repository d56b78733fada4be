"""Stage 2, the controls: :class:`Polyhedron` (planar polygon faces with
holes, built from a mesh file, a CAD shape or arrays, checked to be a closed
solid), its faces and validation, and the primitive shapes of the tests."""
from bipcad.polyhedron.base import Face, Polyhedron

__all__ = ["Face", "Polyhedron"]
