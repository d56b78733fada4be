"""glTF export: valid for the Khronos validator, the animation reproduces the basis, the morph
targets reproduce the BIP (and an assembly's parts at their own t on the shared clock), trimesh
loads it."""
from __future__ import annotations

import warnings

import numpy as np
import pytest
import trimesh

from bipcad import BIP, InvalidParameter, bernstein, bspline_basis, shapes
from bipcad.exact.assembly import Assembly, Component
from bipcad.export.gltf import SampledWeightsWarning, accessor, read_glb, to_glb, write_glb

from _assemblies import three_part_assembly
from _node import validate_gltf
from _user_basis import Squared


def _convex4():
    return [shapes.box((2, 1, 1)), shapes.uv_sphere(1, 12, 6, center=(3, 0, 2)),
            shapes.cone(1, 2, 12, center=(6, 0, 2)), shapes.box((1, 1, 2), center=(9, 0, 0))]


@pytest.fixture(scope="module")
def bips():
    c = _convex4()
    return {
        "cubic": BIP.build(c),
        "linear": BIP.build(c[:2]),
        "quadratic-bspline": BIP.build(c, basis="bspline", degree=2),
        "quintic": BIP.build(c + [shapes.octahedron(center=(0, 4, 0)), shapes.random_convex(center=(4, 4, 0))]),
        "agrel": BIP.build([shapes.l_prism(center=(3, 3, 0)), shapes.box()]),
        # issue 14's tori: 832 AGREL faces, 224 of them tiling the flat top for every t
        "agrel-tori": BIP.build([shapes.torus(2.0, 0.75, 16, 12), shapes.torus(1.5, 0.5, 16, 12, center=(0, 0, 3))]),
        "squared": BIP.build(c[:3], basis=Squared()),  # a user's own basis, not polynomial: sampled
    }


@pytest.fixture(scope="module")
def files(bips, tmp_path_factory):
    folder = tmp_path_factory.mktemp("glb")
    out = {}
    for name, bip in bips.items():
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", SampledWeightsWarning)
            out[name] = write_glb(bip, folder / f"{name}.glb", duration=2.0)
    return out


def test_validator_reports_no_errors_and_no_warnings(files):
    reports = validate_gltf(files.values())
    assert len(reports) == len(files)
    for name, report in zip(files, reports):
        issues = report["issues"]
        assert issues["numErrors"] == 0, (name, issues["messages"])
        assert issues["numWarnings"] == 0, (name, issues["messages"])
        assert report["info"]["hasMorphTargets"] and report["info"]["animationCount"] == 1


def _cubicspline(doc, blob, sampler, tau):
    """The glTF 2.0 spec's CUBICSPLINE interpolation, evaluated here from the file's accessors."""
    keys = accessor(doc, blob, sampler["input"]).astype(float)
    out = accessor(doc, blob, sampler["output"]).astype(float).reshape(len(keys), 3, -1)
    a, v, b = out[:, 0], out[:, 1], out[:, 2]  # in-tangent, value, out-tangent
    res = []
    for x in np.atleast_1d(tau):
        if x <= keys[0]:
            res.append(v[0])
            continue
        if x >= keys[-1]:
            res.append(v[-1])
            continue
        k = np.searchsorted(keys, x, side="right") - 1
        td = keys[k + 1] - keys[k]
        s = (x - keys[k]) / td
        p0, m0, p1, m1 = v[k], td * b[k], v[k + 1], td * a[k + 1]
        res.append((2 * s**3 - 3 * s**2 + 1) * p0 + (s**3 - 2 * s**2 + s) * m0 + (-2 * s**3 + 3 * s**2) * p1
                   + (s**3 - s**2) * m1)
    return np.array(res), len(keys)


def _weight_sampler(doc, node):
    anim = doc["animations"][0]
    (ch,) = [c for c in anim["channels"] if c["target"] == {"node": node, "path": "weights"}]
    s = anim["samplers"][ch["sampler"]]
    assert s["interpolation"] == "CUBICSPLINE"
    return s


@pytest.mark.parametrize("name, degree", [("cubic", 3), ("linear", 1)])
def test_bezier_weights_are_reproduced_exactly_with_two_keyframes(files, name, degree):
    doc, blob = read_glb(files[name])
    t = np.linspace(0, 1, 41)
    w, n_keys = _cubicspline(doc, blob, _weight_sampler(doc, 0), t * 2.0)  # t in [0, 1] -> [0, 2] s
    assert n_keys == 2
    assert np.abs(w - bernstein(t, degree)).max() < 1e-6  # float32 storage; the curve itself is exact
    assert doc["asset"]["extras"]["bipcad"]["sampled"] is False
    assert doc["meshes"][0]["weights"] == [1.0] + [0.0] * degree  # a static viewer shows the first control


def test_bspline_keyframes_per_span(files, bips):
    bip = bips["quadratic-bspline"]
    doc, blob = read_glb(files["quadratic-bspline"])
    knots = bip.basis.knot_vector(len(bip.controls))
    assert len(doc["nodes"]) == len(bip.pieces) == 2
    for j, piece in enumerate(bip.pieces):
        t = np.linspace(piece.span.start, piece.span.stop, 17)[1:-1]
        w, n_keys = _cubicspline(doc, blob, _weight_sampler(doc, j), t * 2.0)
        assert n_keys == 2
        expected = bspline_basis(t, 2, knots)[:, list(piece.span.controls)]
        assert np.abs(w - expected).max() < 1e-6
    # each span's node is shown only inside its span (STEP animation of its scale)
    anim = doc["animations"][0]
    scales = [c for c in anim["channels"] if c["target"]["path"] == "scale"]
    assert len(scales) == 2 and all(anim["samplers"][c["sampler"]]["interpolation"] == "STEP" for c in scales)


def test_higher_degree_is_sampled_and_says_so(bips):
    with pytest.warns(SampledWeightsWarning, match="samples them"):
        data = to_glb(bips["quintic"])
    doc, blob = read_glb(data)
    extras = doc["asset"]["extras"]["bipcad"]
    assert extras["sampled"] is True and extras["max_weight_error"] < 1e-6
    t = np.linspace(0, 1, 101)
    w, n_keys = _cubicspline(doc, blob, _weight_sampler(doc, 0), t * 2.0)
    assert n_keys > 2
    assert np.abs(w - bernstein(t, 5)).max() < 2e-6


def test_a_users_own_basis_is_sampled_within_fit_error(bips):
    bip = bips["squared"]
    with pytest.warns(SampledWeightsWarning, match=r"Squared.*not polynomial.*samples them"):
        data = to_glb(bip, fit_error=1e-7)
    doc, blob = read_glb(data)
    extras = doc["asset"]["extras"]["bipcad"]
    assert extras["sampled"] is True and extras["max_weight_error"] <= 1e-7
    assert extras["basis"] == {"name": "squared"}
    t = np.linspace(0, 1, 201)
    w, n_keys = _cubicspline(doc, blob, _weight_sampler(doc, 0), t * 2.0)
    assert n_keys > 2
    assert np.abs(w - bip.basis.weights(t, 3)).max() < 1e-6  # float32 storage of keys within 1e-7
    assert np.abs(w - bernstein(t**2, 2)).max() < 1e-6


def test_tolerance_is_the_old_name_of_fit_error(bips, tmp_path):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SampledWeightsWarning)
        assert to_glb(bips["quintic"], tolerance=1e-4) == to_glb(bips["quintic"], fit_error=1e-4)
        assert to_glb(bips["quintic"], tolerance=1e-4) != to_glb(bips["quintic"])
        a = write_glb(bips["quintic"], tmp_path / "a.glb", name="m", tolerance=1e-4)
        b = write_glb(bips["quintic"], tmp_path / "b.glb", name="m", fit_error=1e-4)
    assert open(a, "rb").read() == open(b, "rb").read()
    with pytest.raises(InvalidParameter, match="not both"):
        to_glb(bips["quintic"], fit_error=1e-5, tolerance=1e-4)


@pytest.mark.parametrize("name", ["cubic", "quadratic-bspline", "agrel", "agrel-tori", "squared"])
def test_morph_target_sum_is_the_bip(files, bips, name):
    bip = bips[name]
    doc, blob = read_glb(files[name])
    pieces = getattr(bip, "pieces", [bip])
    for j, piece in enumerate(pieces):
        prim = doc["meshes"][doc["nodes"][j]["mesh"]]["primitives"][0]
        base = accessor(doc, blob, prim["attributes"]["POSITION"]).astype(float)
        targets = np.stack([accessor(doc, blob, tg["POSITION"]) for tg in prim["targets"]]).astype(float)
        normals = accessor(doc, blob, prim["attributes"]["NORMAL"]).astype(float)
        tri = accessor(doc, blob, prim["indices"]).reshape(-1, 3).astype(np.int64)
        assert len(targets) == len(piece.span.controls)
        size = float(np.linalg.norm(np.ptp(base, axis=0)))
        for t in np.linspace(piece.span.start, piece.span.stop, 5):
            w, _ = _cubicspline(doc, blob, _weight_sampler(doc, j), (t - pieces[0].span.start) /
                                (pieces[-1].span.stop - pieces[0].span.start) * 2.0)
            pos = base + np.einsum("k,klj->lj", w[0], targets)
            # one vertex per face corner: the BIP's vertex of that corner
            expected = piece.evaluate(t)[piece.structure.loops]
            assert np.abs(pos - expected).max() < 1e-5 * size
            if piece.exact and 0 < t < 1:
                assert trimesh.Trimesh(pos, tri, process=False).volume == pytest.approx(piece.mesh(t).volume,
                                                                                        rel=1e-5)
        # flat shading: the three corners of a triangle carry one normal, its face's constant normal
        assert np.allclose(normals[tri[:, 0]], normals[tri[:, 1]]) and np.allclose(normals[tri[:, 0]],
                                                                                   normals[tri[:, 2]])
        face = np.repeat(np.arange(piece.n_faces), np.diff(piece.structure.offsets))
        assert np.allclose(normals, piece.structure.normals[face], atol=1e-6)
        # counter-clockwise seen from outside, as glTF wants front faces
        p = piece.evaluate(0.5 * (piece.span.start + piece.span.stop))[piece.structure.loops]
        cr = np.cross(p[tri[:, 1]] - p[tri[:, 0]], p[tri[:, 2]] - p[tri[:, 0]])
        assert (np.einsum("ij,ij->i", cr, normals[tri[:, 0]]) >= -1e-12).all()


def test_duration_maps_the_domain(bips):
    doc, blob = read_glb(to_glb(bips["cubic"], duration=5.0))
    s = _weight_sampler(doc, 0)
    assert doc["accessors"][s["input"]]["max"] == [5.0] and doc["accessors"][s["input"]]["min"] == [0.0]
    w, _ = _cubicspline(doc, blob, s, np.array([2.5]))
    assert np.abs(w[0] - bernstein(0.5, 3)).max() < 1e-6
    with pytest.raises(ValueError):
        to_glb(bips["cubic"], duration=0)


def test_trimesh_loads_it(files, bips):
    scene = trimesh.load(files["cubic"])
    assert isinstance(scene, trimesh.Scene) and len(scene.geometry) == 1
    (mesh,) = scene.geometry.values()
    first = bips["cubic"].controls[0]
    # the base positions are the first control's points: a viewer without animation shows it
    assert np.allclose(mesh.bounds, first.bounds, atol=1e-6)
    assert mesh.volume == pytest.approx(first.volume, rel=1e-5)
    for name in ("quadratic-bspline", "agrel"):
        assert len(trimesh.load(files[name]).geometry) >= 1


# ------------------------------------------------------------------ assemblies
def _assembly():
    return three_part_assembly()


@pytest.fixture(scope="module")
def assembly():
    return _assembly()


@pytest.fixture(scope="module")
def assembly_file(assembly, tmp_path_factory):
    return write_glb(assembly, tmp_path_factory.mktemp("glb-assembly") / "table.glb", duration=2.0)


def _step(doc, blob, sampler, x):
    keys = accessor(doc, blob, sampler["input"]).astype(float)
    out = accessor(doc, blob, sampler["output"]).astype(float)
    return out[max(np.searchsorted(keys, x, side="right") - 1, 0)]


def test_assembly_passes_the_validator(assembly_file, assembly):
    (report,) = validate_gltf([assembly_file])
    issues = report["issues"]
    assert issues["numErrors"] == 0 and issues["numWarnings"] == 0, issues["messages"]
    assert report["info"]["hasMorphTargets"] and report["info"]["animationCount"] == 1
    doc, _ = read_glb(assembly_file)
    n_pieces = [len(getattr(b, "pieces", [b])) for b in assembly.bips]
    assert len(doc["nodes"]) == len(doc["meshes"]) == sum(n_pieces) == 4
    assert [n["name"] for n in doc["nodes"]] == ["left", "middle", "right span 0", "right span 1"]
    comps = doc["asset"]["extras"]["bipcad"]["components"]
    assert [c["name"] for c in comps] == assembly.names
    assert [c["window"] for c in comps] == [[0.0, 0.6], [0.2, 0.7], [0.4, 1.0]]
    assert [len(c["spans"]) for c in comps] == n_pieces and comps[2]["nodes"] == [2, 3]
    assert comps[0]["controls"] == [c.name for c in assembly.bips[0].controls]
    # every weights curve covers the whole clip [0, duration]
    anim = doc["animations"][0]
    for ch in anim["channels"]:
        acc = doc["accessors"][anim["samplers"][ch["sampler"]]["input"]]
        assert acc["min"] == [0.0] and (acc["max"] == [2.0] or ch["target"]["path"] == "scale")


def test_assembly_animation_is_each_part_at_its_own_t(assembly_file, assembly):
    doc, blob = read_glb(assembly_file)
    anim = doc["animations"][0]
    comps = doc["asset"]["extras"]["bipcad"]["components"]
    # away from the B-spline's knot (tau = 0.7), at the windows' ends and just inside and outside them
    taus = np.unique(np.r_[np.linspace(0, 1, 97), 0.2, 0.4, 0.6, 0.7 - 1e-3, 0.7 + 1e-3,
                           [w + d for c in comps for w in c["window"] for d in (-1e-4, 1e-4)]])
    taus = taus[(taus >= 0) & (taus <= 1)]
    worst_w = worst_p = 0.0
    for c, (bip, comp) in enumerate(zip(assembly.bips, assembly.components)):
        pieces = getattr(bip, "pieces", [bip])
        nodes = comps[c]["nodes"]
        scales = {ch["target"]["node"]: anim["samplers"][ch["sampler"]] for ch in anim["channels"]
                  if ch["target"]["path"] == "scale"}
        prims = [doc["meshes"][doc["nodes"][n]["mesh"]]["primitives"][0] for n in nodes]
        bases = [accessor(doc, blob, p["attributes"]["POSITION"]).astype(float) for p in prims]
        targets = [np.stack([accessor(doc, blob, tg["POSITION"]) for tg in p["targets"]]).astype(float)
                   for p in prims]
        curves = [_cubicspline(doc, blob, _weight_sampler(doc, n), taus * 2.0)[0] for n in nodes]
        for i, tau in enumerate(taus):
            lt = float(comp.local_time(tau))
            if len(nodes) > 1:  # exactly one span is shown: the one whose knot span holds t
                shown = [j for j, n in enumerate(nodes) if _step(doc, blob, scales[n], tau * 2.0)[0] == 1]
                assert len(shown) == 1, (tau, shown)
                (j,) = shown
                assert pieces[j] is bip.piece(lt), (tau, lt, j)
            else:
                j = 0
            piece = pieces[j]
            w = curves[j][i]
            worst_w = max(worst_w, np.abs(w - piece.weights(lt)).max())
            pos = bases[j] + np.einsum("k,klj->lj", w, targets[j])
            expected = piece.evaluate(lt)[piece.structure.loops]
            size = float(np.linalg.norm(np.ptp(expected, axis=0)))
            worst_p = max(worst_p, np.abs(pos - expected).max() / size)
        # constant outside the window: the first control before it, the last after it
        for j, n in enumerate(nodes):
            first, last = curves[j][0], curves[j][-1]
            # (at the window's ends themselves the keys' float32 times decide; checked above within 1e-6)
            before, after = taus < comp.start - 1e-6, taus > comp.end + 1e-6
            assert np.abs(curves[j][before] - first).max(initial=0.0) < 1e-12
            assert np.abs(curves[j][after] - last).max(initial=0.0) < 1e-12
        if comp.start > 0:
            assert np.allclose(curves[0][0], bip.weights(0.0)[list(pieces[0].span.controls)], atol=1e-12)
        if comp.end < 1:
            assert np.allclose(curves[-1][-1], bip.weights(1.0)[list(pieces[-1].span.controls)], atol=1e-12)
    assert worst_w < 1e-6, worst_w  # float32 storage; the curves themselves are exact
    assert worst_p < 1e-5, worst_p


def test_assembly_trimesh_loads_it_and_too_narrow_windows_are_refused(assembly_file, assembly):
    scene = trimesh.load(assembly_file)
    assert isinstance(scene, trimesh.Scene) and len(scene.geometry) == 4
    bip = assembly.bips[0]
    narrow = Assembly([Component(bip.controls, 0.5, 0.5 + 1e-9, "blink")], [bip], [bip])
    with pytest.raises(ValueError, match="too narrow"):
        to_glb(narrow)


def test_an_exact_bip_is_refused_with_what_to_animate_instead():
    from bipcad import ExactBIP, InvalidParameter
    from bipcad.export.gltf import to_glb

    exact = ExactBIP.build([shapes.l_prism(center=(3, 1, 2)), shapes.octahedron(center=(-2, 4, 1))])
    with pytest.raises(InvalidParameter, match=r"got ExactBIP; for the exact solids write frames .*BIP\.build"):
        to_glb(exact)
