"""bipcad.io.readers: every format, the OFF variants, 8-bit text, precision, and every refusal's message."""
import re
import struct

import numpy as np
import pytest
import trimesh

from bipcad.core.errors import InvalidPolyhedron
from bipcad.io.readers import MeshData, read_mesh, read_off

# a unit cube, outward triangles
CUBE_V = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0],
                   [0, 0, 1], [1, 0, 1], [1, 1, 1], [0, 1, 1]], dtype=float)
CUBE_QUADS = [[0, 3, 2, 1], [4, 5, 6, 7], [0, 1, 5, 4], [1, 2, 6, 5], [2, 3, 7, 6], [3, 0, 4, 7]]
CUBE_T = np.array([[q[0], q[1], q[2]] for q in CUBE_QUADS] + [[q[0], q[2], q[3]] for q in CUBE_QUADS])


def _volume(v, tri):
    v = np.asarray(v)
    tri = np.asarray(tri)
    return np.einsum("ij,ij->i", v[tri[:, 0]], np.cross(v[tri[:, 1]], v[tri[:, 2]])).sum() / 6.0


def _tri(mesh: MeshData):
    if mesh.is_triangles:
        return mesh.faces
    return np.array([[f[0], f[i], f[i + 1]] for f in mesh.faces for i in range(1, len(f) - 1)])


def _write(tmp_path, name, data):
    p = tmp_path / name
    p.write_bytes(data if isinstance(data, bytes) else data.encode("ascii"))
    return p


def _stl_ascii(v, tri, comment=""):
    out = [f"solid cube {comment}"]
    for a, b, c in tri:
        n = np.cross(v[b] - v[a], v[c] - v[a])
        out.append(f"facet normal {n[0]} {n[1]} {n[2]}\n outer loop")
        out += ["  vertex " + " ".join(repr(float(x)) for x in v[k]) for k in (a, b, c)]
        out.append(" endloop\nendfacet")
    out.append("endsolid cube")
    return "\n".join(out) + "\n"


def _stl_binary(v, tri, header=b"binary"):
    body = b"".join(struct.pack("<12fH", 0, 0, 0, *v[a], *v[b], *v[c], 0) for a, b, c in tri)
    return header.ljust(80, b" ") + struct.pack("<I", len(tri)) + body


def _ply_binary(v, tri, vtype):
    code = {"float": "f", "double": "d"}[vtype]
    head = (f"ply\nformat binary_little_endian 1.0\nelement vertex {len(v)}\nproperty {vtype} x\n"
            f"property {vtype} y\nproperty {vtype} z\nelement face {len(tri)}\n"
            "property list uchar int vertex_indices\nend_header\n").encode("ascii")
    body = b"".join(struct.pack(f"<3{code}", *p) for p in v)
    body += b"".join(struct.pack("<B3i", 3, *t) for t in tri)
    return head + body


def _off(v, faces, header="OFF"):
    lines = [header, f"{len(v)} {len(faces)} 0"]
    lines += [" ".join(repr(float(x)) for x in p) for p in v]
    lines += [" ".join(str(x) for x in [len(f), *f]) for f in faces]
    return "\n".join(lines) + "\n"


# ---------------------------------------------------------------- formats


def _assert_cube(mesh, fmt, precision):
    assert mesh.format == fmt
    assert mesh.precision == precision
    assert mesh.vertices.dtype == np.float64 and mesh.vertices.shape[1] == 3
    if mesh.is_triangles:
        assert mesh.faces.dtype == np.int64 and mesh.faces.shape[1] == 3
    assert np.isclose(_volume(mesh.vertices, _tri(mesh)), 1.0)
    assert np.allclose(mesh.vertices.min(axis=0), 0) and np.allclose(mesh.vertices.max(axis=0), 1)


def test_binary_stl(tmp_path):
    mesh = read_mesh(_write(tmp_path, "c.stl", _stl_binary(CUBE_V, CUBE_T)))
    _assert_cube(mesh, "stl-binary", "float32")
    assert len(mesh.faces) == 12


def test_binary_stl_whose_header_starts_with_solid(tmp_path):
    mesh = read_mesh(_write(tmp_path, "c.stl", _stl_binary(CUBE_V, CUBE_T, header=b"solid SolidWorks export")))
    _assert_cube(mesh, "stl-binary", "float32")


def test_ascii_stl_keeps_every_digit(tmp_path):
    v = CUBE_V + np.array([1000.1, 0.3, 1e-7])
    mesh = read_mesh(_write(tmp_path, "c.stl", _stl_ascii(v, CUBE_T)))
    assert mesh.format == "stl-ascii" and mesh.precision is None
    assert np.isclose(_volume(mesh.vertices, mesh.faces), 1.0)
    # exact as written: every coordinate is one of the file's doubles
    assert set(np.unique(mesh.vertices[:, 0])) == set(np.unique(v[:, 0]))


def test_obj_triangles_and_polygons(tmp_path):
    tri = "".join(f"v {x} {y} {z}\n" for x, y, z in CUBE_V)
    tri += "".join(f"f {a + 1} {b + 1} {c + 1}\n" for a, b, c in CUBE_T)
    mesh = read_mesh(_write(tmp_path, "t.obj", tri))
    _assert_cube(mesh, "obj", None)
    assert isinstance(mesh.faces, np.ndarray) and mesh.faces.shape == (12, 3)
    quads = "".join(f"v {x} {y} {z}\n" for x, y, z in CUBE_V) + "vt 0 0\nvn 0 0 1\n" + "".join(
        "f " + " ".join(f"{i + 1}/1/1" for i in q) + "\n" for q in CUBE_QUADS)
    mesh = read_mesh(_write(tmp_path, "q.obj", quads))
    _assert_cube(mesh, "obj", None)
    assert not mesh.is_triangles and [list(f) for f in mesh.faces] == CUBE_QUADS


def test_obj_negative_indices_groups_and_continuations(tmp_path):
    text = "mtllib none.mtl\no cube\n"
    for q in CUBE_QUADS:  # each face defines its own four vertices, referenced relatively
        text += "".join(f"v {x} {y} {z} 0.5 0.5 0.5\n" for x, y, z in CUBE_V[q])
        text += "g side\nusemtl red\ns 1\nf -4 -3 \\\n -2 -1\n"
    mesh = read_mesh(_write(tmp_path, "n.obj", text))
    _assert_cube(mesh, "obj", None)
    assert len(mesh.vertices) == 24 and all(len(f) == 4 for f in mesh.faces)


def test_obj_non_convex_polygon_is_kept_whole(tmp_path):
    # an L-shaped hexagon: a fan from its reflex corner would cover outside it
    text = "v 1 1 0\nv 1 2 0\nv 0 2 0\nv 0 0 0\nv 2 0 0\nv 2 1 0\nf 1 2 3 4 5 6\n"
    mesh = read_mesh(_write(tmp_path, "l.obj", text))
    assert [list(f) for f in mesh.faces] == [[0, 1, 2, 3, 4, 5]]


def test_ply_binary_float_and_double(tmp_path):
    mesh = read_mesh(_write(tmp_path, "f.ply", _ply_binary(CUBE_V, CUBE_T, "float")))
    _assert_cube(mesh, "ply-binary", "float32")
    v = CUBE_V + 0.1  # 0.1 is not a float32
    mesh = read_mesh(_write(tmp_path, "d.ply", _ply_binary(v, CUBE_T, "double")))
    assert mesh.format == "ply-binary" and mesh.precision is None
    assert np.array_equal(mesh.vertices, v)


def test_ply_ascii(tmp_path):
    head = (f"ply\nformat ascii 1.0\nelement vertex 8\nproperty float x\nproperty float y\nproperty float z\n"
            "element face 12\nproperty list uchar int vertex_indices\nend_header\n")
    body = "".join(f"{x} {y} {z}\n" for x, y, z in CUBE_V) + "".join(f"3 {a} {b} {c}\n" for a, b, c in CUBE_T)
    _assert_cube(read_mesh(_write(tmp_path, "a.ply", head + body)), "ply-ascii", None)


def test_3mf_and_glb(tmp_path):
    m = trimesh.Trimesh(CUBE_V, CUBE_T, process=False)
    m.export(tmp_path / "c.3mf")
    m.export(tmp_path / "c.glb")
    _assert_cube(read_mesh(tmp_path / "c.3mf"), "3mf", None)
    _assert_cube(read_mesh(tmp_path / "c.glb"), "glb", "float32")
    for name, data in m.export(file_type="gltf").items():  # the .gltf and its .bin buffers
        (tmp_path / name).write_bytes(data)
    _assert_cube(read_mesh(tmp_path / "model.gltf"), "gltf", "float32")


# ---------------------------------------------------------------- OFF variants


def test_off_plain_quads(tmp_path):
    mesh = read_mesh(_write(tmp_path, "c.off", _off(CUBE_V, CUBE_QUADS)))
    _assert_cube(mesh, "off", None)
    assert [list(f) for f in mesh.faces] == CUBE_QUADS


def test_off_triangles_give_an_array(tmp_path):
    mesh = read_mesh(_write(tmp_path, "c.off", _off(CUBE_V, CUBE_T.tolist())))
    assert isinstance(mesh.faces, np.ndarray) and np.array_equal(mesh.faces, CUBE_T)


def test_off_comments_blank_lines_counts_on_header_line(tmp_path):
    lines = ["# written by hand", "", "OFF 8 6 12   # counts on the header line", "# the vertices"]
    lines += [f"{x} {y} {z}  # vertex {i}" for i, (x, y, z) in enumerate(CUBE_V)]
    lines += ["", "   # faces"] + [f"4 {' '.join(map(str, q))} # a quad" for q in CUBE_QUADS] + ["# end"]
    mesh = read_mesh(_write(tmp_path, "c.off", "\n".join(lines)))
    _assert_cube(mesh, "off", None)
    assert [list(f) for f in mesh.faces] == CUBE_QUADS


@pytest.mark.parametrize("header, extra", [
    ("COFF", " 255 0 0 255"),            # vertex colours
    ("NOFF", " 0.577 0.577 0.577"),      # vertex normals
    ("CNOFF", " 0 0 1 0.5 0.5 0.5 1"),   # normals and colours
    ("STOFF", " 0.25 0.75"),             # texture coordinates
    ("STCNOFF", " 0 0 1 1 1 1 1 0.5 0.5"),
    ("nOFF 3", ""),                      # dimension given
])
def test_off_header_variants_ignore_vertex_attributes(tmp_path, header, extra):
    lines = [header, "8 6 0"] + [f"{x} {y} {z}{extra}" for x, y, z in CUBE_V]
    lines += [f"4 {' '.join(map(str, q))}" for q in CUBE_QUADS]
    mesh = read_mesh(_write(tmp_path, "c.off", "\n".join(lines) + "\n"))
    _assert_cube(mesh, "off", None)
    assert np.array_equal(mesh.vertices, CUBE_V)


def test_off_face_colours_and_mixed_polygon_sizes(tmp_path):
    # the cube's top split into a triangle and a pentagon-ish pair: faces of sizes 3, 4, 5 (a
    # vertex in the middle of the top's edge 4-5)
    v = np.vstack([CUBE_V, [[0.5, 0, 1]]])
    faces = [[0, 3, 2, 1], [4, 8, 6, 7], [8, 5, 6], [0, 1, 5, 8, 4], [1, 2, 6, 5], [2, 3, 7, 6], [3, 0, 4, 7]]
    colours = ["255 0 0", "0 255 0 255", "0.1 0.2 0.3 1.0", "7", "", "1 1 1", "0 0 0 0"]
    lines = ["OFF", "9 7 0"] + [" ".join(map(repr, p.tolist())) for p in v]
    lines += [f"{len(f)} {' '.join(map(str, f))} {c}" for f, c in zip(faces, colours)]
    mesh = read_mesh(_write(tmp_path, "m.off", "\n".join(lines) + "\n"))
    assert [list(f) for f in mesh.faces] == faces
    assert np.isclose(_volume(mesh.vertices, _tri(mesh)), 1.0)


def test_off_vertices_and_faces_running_over_lines(tmp_path):
    text = "OFF\n8 6 0\n" + "".join(f"{x} {y}\n{z}\n" for x, y, z in CUBE_V)
    text += "".join(f"4\n{' '.join(map(str, q))}\n" for q in CUBE_QUADS)
    _assert_cube(read_mesh(_write(tmp_path, "c.off", text)), "off", None)


def test_off_without_header_keyword(tmp_path):
    text = _off(CUBE_V, CUBE_QUADS).split("\n", 1)[1]
    _assert_cube(read_mesh(_write(tmp_path, "c.off", text)), "off", None)


def test_off_4d_and_binary_refused(tmp_path):
    lines = ["4OFF", "8 6 0"] + [f"{x} {y} {z} 1" for x, y, z in CUBE_V]
    lines += [f"4 {' '.join(map(str, q))}" for q in CUBE_QUADS]
    p = _write(tmp_path, "h.off", "\n".join(lines))
    with pytest.raises(InvalidPolyhedron, match=r"h\.off: line 1: 4OFF gives 4-dimensional vertices; bipcad reads 3D"):
        read_mesh(p)
    with pytest.raises(InvalidPolyhedron, match="5-dimensional"):
        read_mesh(_write(tmp_path, "n.off", "nOFF 5\n1 1 0\n0 0 0 0 0\n3 0 0 0\n"))
    with pytest.raises(InvalidPolyhedron, match="binary OFF is not supported"):
        read_mesh(_write(tmp_path, "b.off", b"OFF BINARY\n\x00\x00\x00\x08"))


def test_off_errors_name_the_line(tmp_path):
    good = _off(CUBE_V, CUBE_QUADS)
    with pytest.raises(InvalidPolyhedron,
                       match=r"c\.off: line 12: face 1 refers to vertex 9, but the file has vertices 0\.\.7"):
        read_mesh(_write(tmp_path, "c.off", good.replace("4 4 5 6 7", "4 4 5 6 9")))
    with pytest.raises(InvalidPolyhedron,
                       match=r"ends early \(the header gives 8 vertices and 6 faces; it ends in face 4"):
        read_mesh(_write(tmp_path, "c.off", "\n".join(good.splitlines()[:-2])))
    with pytest.raises(InvalidPolyhedron, match=r"line 3: vertex 0 has a coordinate that is not a number"):
        read_mesh(_write(tmp_path, "c.off", good.replace("0.0 0.0 0.0", "0.0 zero 0.0", 1)))
    with pytest.raises(InvalidPolyhedron, match=r"face 0 has 2 vertices"):
        read_mesh(_write(tmp_path, "c.off", good.replace("4 0 3 2 1", "2 0 3")))


def test_read_off_compat_returns_a_triangulated_trimesh(tmp_path):
    mesh = read_off(_write(tmp_path, "c.off", _off(CUBE_V, CUBE_QUADS)))
    assert isinstance(mesh, trimesh.Trimesh) and len(mesh.faces) == 12
    assert np.isclose(mesh.volume, 1.0)
    from bipcad.verify.reference import read_off as from_reference
    assert from_reference is read_off


# ---------------------------------------------------------------- 8-bit text


@pytest.mark.parametrize("encoding, word", [("latin-1", "Pièce usinée à 20 °C, ±0.1"),
                                            ("cp1252", "“Größe” – 5 €")])
def test_8bit_comments_in_obj_and_ascii_stl(tmp_path, encoding, word):
    obj = f"# {word}\n" + "".join(f"v {x} {y} {z}\n" for x, y, z in CUBE_V)
    obj += "".join(f"f {a + 1} {b + 1} {c + 1} # {word}\n" for a, b, c in CUBE_T)
    data = obj.encode(encoding)
    with pytest.raises(UnicodeDecodeError):
        data.decode("utf-8")
    _assert_cube(read_mesh(_write(tmp_path, "c.obj", data)), "obj", None)
    data = _stl_ascii(CUBE_V, CUBE_T, comment=word).encode(encoding)
    with pytest.raises(UnicodeDecodeError):
        data.decode("utf-8")
    _assert_cube(read_mesh(_write(tmp_path, "c.stl", data)), "stl-ascii", None)
    off = f"OFF # {word}\n" + _off(CUBE_V, CUBE_QUADS).split("\n", 1)[1]
    _assert_cube(read_mesh(_write(tmp_path, "c.off", off.encode(encoding))), "off", None)


def test_utf8_with_bom(tmp_path):
    data = "\ufeff# ünïcode\n".encode("utf-8") + _off(CUBE_V, CUBE_QUADS).encode("ascii")
    _assert_cube(read_mesh(_write(tmp_path, "c.off", data)), "off", None)


def test_charset_normalizer_is_installed():
    # trimesh guesses encodings with it; without it every unreadable text mesh reports its absence
    import charset_normalizer  # noqa: F401


# ---------------------------------------------------------------- refusals


def _refused(path, pattern):
    with pytest.raises(InvalidPolyhedron) as info:
        read_mesh(path)
    msg = str(info.value)
    assert msg.startswith(str(path)), msg
    assert re.search(pattern, msg), msg
    assert "ModuleNotFoundError" not in msg and "charset_normalizer" not in msg
    return msg


def test_missing_folder_empty_unknown(tmp_path):
    _refused(tmp_path / "nope.stl", r": no such file$")
    (tmp_path / "dir.stl").mkdir()
    _refused(tmp_path / "dir.stl", r": is a folder, not a mesh file")
    _refused(_write(tmp_path, "e.obj", b""), r": the file is empty$")
    _refused(_write(tmp_path, "x.dwg", b"AC1015"), r": unknown mesh file type '\.dwg' \(bipcad reads \.stl, \.obj")
    _refused(_write(tmp_path, "noext", b"solid"), r"unknown mesh file type '\(no extension\)'")
    _refused(_write(tmp_path, "x.scad", b"cube(1);"), r"OpenSCAD source is rendered by Polyhedron\.load")


@pytest.mark.parametrize("name", ["g.stl", "g.obj", "g.off", "g.ply", "g.3mf", "g.glb", "g.gltf"])
@pytest.mark.parametrize("data", [b"hello world, this is not a mesh\n", bytes(range(256)) * 3])
def test_garbage_is_not_a_mesh_file(tmp_path, name, data):
    _refused(_write(tmp_path, name, data), r" is not a mesh file \(.+\)$")


def test_binary_stl_count_disagrees_with_size(tmp_path):
    data = _stl_binary(CUBE_V, CUBE_T)
    msg = _refused(_write(tmp_path, "t.stl", data[:-20]), r"t\.stl is not a mesh file")
    assert "header gives 12 triangles, 684 bytes, but the file has 664 bytes" in msg
    _refused(_write(tmp_path, "t.stl", data + b"\x00" * 50), r"gives 12 triangles, 684 bytes, but the file has 734")
    _refused(_write(tmp_path, "s.stl", b"tiny"), r"shorter than a binary STL header")


def test_no_triangles(tmp_path):
    _refused(_write(tmp_path, "p.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\n"),
             r"p\.obj: the file contains no triangles \(3 vertices, no faces\)")
    _refused(_write(tmp_path, "z.stl", _stl_binary(CUBE_V, CUBE_T[:0])), r": the file contains no triangles")
    _refused(_write(tmp_path, "a.stl", "solid empty\nendsolid empty\n"), r": the file contains no triangles")
    _refused(_write(tmp_path, "z.off", "OFF\n3 0 0\n0 0 0\n1 0 0\n0 1 0\n"), r": the file contains no triangles")
    _refused(_write(tmp_path, "c.off", "# nothing\n\n"), r": the file contains no triangles")


def test_obj_errors_name_the_line(tmp_path):
    head = "".join(f"v {x} {y} {z}\n" for x, y, z in CUBE_V)
    _refused(_write(tmp_path, "o.obj", head + "f 1 2 9\n"), r"line 9: a face refers to vertex 9, but the file has 8")
    _refused(_write(tmp_path, "o.obj", head + "f 1 2 x\n"), r"line 9: face index 'x' is not an integer")
    _refused(_write(tmp_path, "o.obj", head + "f 0 1 2\n"), r"line 9: face index 0")
    _refused(_write(tmp_path, "o.obj", head + "f -9 1 2\n"), r"line 9: face index '-9' points before the first")
    _refused(_write(tmp_path, "o.obj", head + "f 1 2\n"), r"line 9: a face needs at least 3 vertices")
    _refused(_write(tmp_path, "o.obj", "v 0 0 q\n" + head + "f 1 2 3\n"),
             r"line 1: a vertex coordinate is not a number")
    _refused(_write(tmp_path, "o.obj", "v 0 0 nan\n" + head + "f 1 2 3\n"),
             r"vertex 0 has a coordinate that is not finite")
