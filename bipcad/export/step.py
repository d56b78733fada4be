"""STEP files of frames: a computed mesh cleaned for OCCT's B-rep checks,
its coplanar triangles merged into planar faces, written as AP214."""
from __future__ import annotations

import contextlib
import os

import numpy as np

from bipcad.cad.brep import require_ocp
from bipcad.cad.solid import OCCT_CONFUSION, mesh_to_solid
from bipcad.core.errors import BipcadError, InvalidPolyhedron
from bipcad.core.manifold import simplified
from bipcad.core.tolerance import TOL, Tolerance
from bipcad.polyhedron.base import Polyhedron

__all__ = ["frame_shape", "solid_polyhedron", "step_bytes"]


def solid_polyhedron(vertices: np.ndarray, triangles: np.ndarray, name: str = "S(t)"):
    """A computed mesh (a frame, a union) cleaned for a B-rep: vertex copies and slivers
    closer than ten times OCCT's confusion distance are welded as well as those within
    bipcad's own tolerance (a union of pieces keeps edges of 1e-8 where inputs were
    stored in 32-bit floats; OCCT would merge their ends and refuse the face).

    Parameters
    ----------
    vertices : (n, 3) float
    triangles : (m, 3) int

    Returns
    -------
    Polyhedron
    """
    floor = Tolerance(TOL.relative, TOL.angle, 10.0 * OCCT_CONFUSION)
    return Polyhedron.from_internal(vertices, triangles, floor, name=name)


def frame_shape(vertices: np.ndarray, triangles: np.ndarray, name: str = "S(t)"):
    """A computed closed mesh (a frame) as an OCP B-rep: :func:`mesh_to_solid` of
    :func:`solid_polyhedron`.

    Where OCCT refuses that (a union of convex BIPs that runs two sheets of its surface
    within 1e-6 of each other, with edges of 1e-12 between them: the frame of OpenSCAD's
    example004 with a torus, whose weld at the floor left an edge of four triangles), the
    mesh is first simplified by manifold3d within the same floor, ten times OCCT's
    confusion distance: every surface moves by less than that, and the surface stays a
    manifold (example004's frame: 16,014 triangles to 2,198, volume 4.5e-8 less).

    Returns
    -------
    TopoDS_Solid or TopoDS_Compound
        As :func:`bipcad.cad.solid.mesh_to_solid`.

    Raises
    ------
    BipcadError
        (internal) Where the simplified mesh is refused too.
    """
    require_ocp()
    try:
        return mesh_to_solid(solid_polyhedron(vertices, triangles, name=name))
    except (BipcadError, InvalidPolyhedron) as exc:
        first = str(exc)
    v, tri = simplified(vertices, triangles, 10.0 * OCCT_CONFUSION)
    try:
        return mesh_to_solid(solid_polyhedron(v, tri, name=name))
    except (BipcadError, InvalidPolyhedron) as exc:
        raise BipcadError(f"internal: {name} could not become a valid B-rep ({first}), nor once simplified within "
                          f"{10.0 * OCCT_CONFUSION:g} ({exc}); please report this") from None


def step_bytes(vertices: np.ndarray, triangles: np.ndarray, name: str = "frame") -> bytes:
    """A closed triangle mesh as a STEP file (AP214) whose coplanar triangles are
    merged into planar faces: one solid per piece of the mesh (several solids in
    one file when it is in several pieces; a cavity is an inner shell), made by
    :func:`frame_shape`."""
    import tempfile

    from OCP.IFSelect import IFSelect_RetDone
    from OCP.STEPControl import STEPControl_AsIs, STEPControl_Writer

    shape = frame_shape(vertices, triangles, name=name)
    with tempfile.TemporaryDirectory() as tmp, _quiet_stdout():  # OCCT prints its transfer report
        writer = STEPControl_Writer()
        writer.Transfer(shape, STEPControl_AsIs)
        path = os.path.join(tmp, f"{name}.step")
        if writer.Write(path) != IFSelect_RetDone:
            raise InvalidPolyhedron("the STEP writer failed")
        with open(path, "rb") as fh:
            return fh.read()


@contextlib.contextmanager
def _quiet_stdout():
    """Send what C++ code writes to file descriptor 1 (OCCT's STEP writer reports every
    transfer there) to /dev/null for the duration; Python's own stdout is flushed first."""
    import sys

    try:
        fd = sys.stdout.fileno()
    except (AttributeError, OSError, ValueError):  # no real stdout (captured, or closed): nothing to silence
        yield
        return
    sys.stdout.flush()
    saved = os.dup(fd)
    try:
        with open(os.devnull, "wb") as null:
            os.dup2(null.fileno(), fd)
        yield
    finally:
        os.dup2(saved, fd)
        os.close(saved)
