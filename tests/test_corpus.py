"""Real files from public repositories (tests/data/SOURCES) load as themselves, and
broken ones are refused.

``tests/data/corpus.json`` was written by ``tests/data/classify.py`` from an
independent reading (trimesh, welded by position, plus its own winding-number
and crossing checks): every "valid" file is a closed oriented manifold with
positive volume (possibly several disjoint bodies), every "refused" one is not
the boundary of a solid (open, non-manifold, self-intersecting, overlapping
bodies, no triangles, unreadable).

- valid mesh: ``Polyhedron.load`` succeeds; the volume matches the recorded one
  within ``max(1e-6 V, tol * area)``; the symmetric Hausdorff distance between
  the loaded surface and trimesh's reading of the file is at most 1e-6 of the
  bounding-box diagonal (measured on the vertices and 2,000 area samples of
  each surface, exact point-to-triangle distances).
- refused mesh: ``InvalidPolyhedron`` whose message names the file.
- .scad: ``Polyhedron.load`` renders through openscad; the result is closed and
  has the volume of openscad's own (binary) STL export read by trimesh, within
  1e-6 relative.
"""
from __future__ import annotations

import json
import os
import subprocess
import warnings

import numpy as np
import pytest
import trimesh

from bipcad.core.errors import InvalidPolyhedron
from bipcad.polyhedron.base import Polyhedron

DATA = os.path.join(os.path.dirname(os.path.abspath(__file__)), "data")
with open(os.path.join(DATA, "corpus.json")) as _f:
    CORPUS = json.load(_f)

MESHES = [e for e in CORPUS if e["path"].startswith("meshes/")]
VALID = [e for e in MESHES if e["expect"] == "valid"]
REFUSED = [e for e in MESHES if e["expect"] == "refused"]
SCAD = [e for e in CORPUS if e["path"].endswith(".scad")]
SAMPLES = 2000
HAUSDORFF = 1e-6  # of the bounding-box diagonal


def _id(entry):
    return entry["path"].split("/", 1)[1] if entry["path"].startswith("meshes/") else entry["path"]


def reading(path) -> trimesh.Trimesh:
    """trimesh's reading of a file, by position only (UV/normal seams do not split
    vertices), welded: the same reading classify.py recorded."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        m = trimesh.load(path, force="mesh", process=True)
        m = trimesh.Trimesh(np.asarray(m.vertices, float), np.asarray(m.faces), process=True)
        m.merge_vertices()
    return m


def _one_way(points: np.ndarray, mesh: trimesh.Trimesh) -> tuple[float, np.ndarray]:
    """Largest distance from points to the mesh's surface, and the point where it is."""
    _, dist, _ = trimesh.proximity.closest_point(mesh, points)
    i = int(np.argmax(dist))
    return float(dist[i]), points[i]


def _samples(mesh: trimesh.Trimesh, seed: int) -> np.ndarray:
    area_points, _ = trimesh.sample.sample_surface(mesh, SAMPLES, seed=seed)
    return np.vstack([mesh.vertices, area_points])


def hausdorff(a: trimesh.Trimesh, b: trimesh.Trimesh) -> tuple[float, str]:
    """Symmetric Hausdorff distance between two surfaces (on vertices and area samples)."""
    d_ab, p_ab = _one_way(_samples(a, 1), b)
    d_ba, p_ba = _one_way(_samples(b, 2), a)
    if d_ab >= d_ba:
        return d_ab, f"loaded surface point {p_ab.tolist()} is {d_ab:.3g} from the file's surface"
    return d_ba, f"file's surface point {p_ba.tolist()} is {d_ba:.3g} from the loaded surface"


def _loaded_mesh(poly: Polyhedron) -> trimesh.Trimesh:
    return trimesh.Trimesh(np.asarray(poly.vertices, float), np.asarray(poly.triangles), process=False)


def test_corpus_is_complete():
    """Every file under meshes/ and scad/ is classified, every entry exists, and both
    kinds (and multi-body valid files) are present."""
    on_disk = {os.path.relpath(os.path.join(dp, f), DATA).replace(os.sep, "/")
               for sub in ("meshes", "scad") for dp, _, fs in os.walk(os.path.join(DATA, sub)) for f in fs}
    assert on_disk == {e["path"] for e in CORPUS}
    sources = open(os.path.join(DATA, "SOURCES")).read()
    for e in CORPUS:
        assert f"\n{e['path']}\t" in sources, f"{e['path']} is not in tests/data/SOURCES"
    assert len(VALID) >= 20 and len(REFUSED) >= 10 and len(SCAD) >= 5
    assert any(e["bodies"] > 1 for e in VALID)
    assert all(e["volume"] and e["volume"] > 0 for e in VALID)


def _obj_polygons(path):
    """The vertices and polygon faces of an OBJ file as written (backslash continuations
    joined), read here with no library: the reference for files trimesh misreads."""
    text = open(path, encoding="latin-1").read().replace("\\\n", " ")
    verts, faces = [], []
    for line in text.splitlines():
        parts = line.split()
        if parts and parts[0] == "v":
            verts.append([float(x) for x in parts[1:4]])
        elif parts and parts[0] == "f":
            faces.append([int(x.split("/")[0]) - 1 for x in parts[1:]])
    return np.array(verts), faces


def _check_against_polygons(entry, path, poly, tol):
    """Files whose polygons trimesh cannot read (continuation lines, non-convex n-gons): the
    volume recorded by hand, every vertex of the file on the loaded surface, every loaded
    vertex a vertex of the file, and every loaded face in the plane of a face of the file."""
    verts, faces = _obj_polygons(path)
    expected = entry["volume"]
    assert abs(poly.volume - expected) <= max(1e-9 * expected, tol * poly.area), (poly.volume, expected)
    _, dist, _ = trimesh.proximity.closest_point(_loaded_mesh(poly), verts)
    assert dist.max() <= tol, f"a vertex of the file is {dist.max():.3g} off the loaded surface"
    d = np.min(np.linalg.norm(poly.vertices[:, None, :] - verts[None, :, :], axis=2), axis=1)
    assert d.max() == 0.0, "a loaded vertex is not a vertex of the file"
    planes = []
    for f in faces:
        q = verts[f]
        n = np.cross(q, np.roll(q, -1, axis=0)).sum(axis=0)
        n /= np.linalg.norm(n)
        planes.append((n, float(n @ q[0])))
    for loops, normal in zip(poly.face_loops, poly.face_normals):
        pts = poly.vertices[np.concatenate(loops)]
        assert any(n @ normal > 1 - 1e-9 and np.abs(pts @ n - off).max() <= tol for n, off in planes)


@pytest.mark.parametrize("entry", VALID, ids=_id)
def test_valid_file_loads_as_itself(entry):
    path = os.path.join(DATA, entry["path"])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # repairs may warn; what loads is checked below
        poly = Polyhedron.load(path)
    tol = poly.tolerance.linear(poly.vertices)
    if entry.get("reference") == "polygons":
        _check_against_polygons(entry, path, poly, tol)
        return
    ref = reading(path)
    expected = entry["volume"]
    assert abs(ref.volume - expected) <= 1e-9 * expected, "trimesh's reading changed since classify.py ran"
    bound = max(1e-6 * expected, tol * ref.area)
    assert abs(poly.volume - expected) <= bound, (
        f"{entry['path']}: volume {poly.volume!r}, file {expected!r} (|diff| {abs(poly.volume - expected):.3g} "
        f"> {bound:.3g})")
    diagonal = float(np.linalg.norm(np.ptp(ref.vertices, axis=0)))
    dist, where = hausdorff(_loaded_mesh(poly), ref)
    assert dist <= HAUSDORFF * diagonal, (
        f"{entry['path']}: Hausdorff {dist:.3g} = {dist / diagonal:.3g} of the diagonal > {HAUSDORFF:g}; {where}")


@pytest.mark.parametrize("entry", REFUSED, ids=_id)
def test_broken_file_is_refused_by_name(entry):
    path = os.path.join(DATA, entry["path"])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with pytest.raises(InvalidPolyhedron) as err:
            poly = Polyhedron.load(path)
            pytest.fail(f"{entry['path']} ({entry['why']}) loaded as {poly!r}, volume {poly.volume!r}")
    assert os.path.basename(path) in str(err.value)


@pytest.mark.parametrize("entry", SCAD, ids=_id)
def test_openscad_example_loads_with_openscads_volume(entry, tmp_path):
    path = os.path.join(DATA, entry["path"])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        poly = Polyhedron.load(path)
    stl = tmp_path / "openscad.stl"
    run = subprocess.run(["openscad", "--export-format", "binstl", "-o", str(stl), path],
                         capture_output=True, text=True, timeout=120, cwd=tmp_path)
    assert run.returncode == 0, run.stderr[-2000:]
    ref = reading(stl)
    assert ref.is_watertight and ref.is_winding_consistent and ref.volume > 0
    loaded = _loaded_mesh(poly)
    loaded.merge_vertices()
    assert loaded.is_watertight and loaded.is_winding_consistent, f"{entry['path']}: the loaded solid is not closed"
    assert abs(poly.volume - ref.volume) <= 1e-6 * ref.volume, (
        f"{entry['path']}: volume {poly.volume!r}, openscad's export {ref.volume!r}")
