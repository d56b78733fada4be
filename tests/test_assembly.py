"""Assemblies: several BIPs on one clock (the paper's Fig. 6 convention), their frames and errors.

Oracles: support functions (the union of parts has h(d) = max over parts of
sum_k w_k h_k(d), each part at its own t), manifold3d's Minkowski sums of the
parts' controls unioned by manifold3d, and the controls themselves outside a
part's window.
"""
from __future__ import annotations

import json
import os

import numpy as np
import pytest
import trimesh

from bipcad import InvalidParameter, shapes
from bipcad.exact.assembly import Assembly, Component
from bipcad.core.bases import bernstein
from bipcad.cli import main
from bipcad.export.frames import export_frames
from bipcad.verify.reference import minkowski_manifold

FAR = np.array([40.0, -25.0, 12.0])  # keep the parts away from the origin


def _parts():
    # a post (block -> cylinder -> block) under a slab (block -> cone -> block); they overlap
    post = [shapes.box((0.5, 0.5, 2.2), center=FAR + (0, 0, 1.1)), shapes.cylinder(0.2, 2.2, 8, center=FAR + (0, 0, 1.1)),
            shapes.box((0.5, 0.5, 2.2), center=FAR + (0, 0, 1.1))]
    slab = [shapes.box((3, 2, 0.4), center=FAR + (0, 0, 2.1)), shapes.cone(1.5, 0.4, 12, center=FAR + (0, 0, 1.9)),
            shapes.box((3, 2, 0.4), center=FAR + (0, 0, 2.1))]
    return [Component(post, 0.0, 0.6, "post"), Component(slab, 0.4, 1.0, "slab")]


@pytest.fixture(scope="module")
def assembly():
    return Assembly.build(_parts())


def _directions(n=200, seed=3):
    d = np.random.default_rng(seed).normal(size=(n, 3))
    return d / np.linalg.norm(d, axis=1, keepdims=True)


def test_local_times_follow_the_windows(assembly):
    assert assembly.names == ["post", "slab"]
    assert np.allclose(assembly.local_times(0.0), [0.0, 0.0])
    assert np.allclose(assembly.local_times(0.3), [0.5, 0.0])
    assert np.allclose(assembly.local_times(0.5), [0.5 / 0.6, 0.1 / 0.6])
    assert np.allclose(assembly.local_times(0.8), [1.0, 4 / 6])
    assert np.allclose(assembly.local_times(1.0), [1.0, 1.0])
    w = assembly.weights(0.3)
    assert np.allclose(w[0], bernstein(0.5, 2)) and np.allclose(w[1], [1, 0, 0])
    for bad in (-0.1, 1.5, "x"):
        with pytest.raises(InvalidParameter, match="t"):
            assembly.local_times(bad)


@pytest.mark.parametrize("tau", [0.0, 0.2, 0.45, 0.5, 0.7, 1.0])
def test_union_has_the_support_of_its_parts(assembly, tau):
    mesh = assembly.solid(tau)
    assert mesh.is_watertight and mesh.volume > 0
    d = _directions()
    got = (mesh.vertices @ d.T).max(axis=0)
    want = np.max([sum(w * c.support(d) for w, c in zip(ws, b.controls))
                   for ws, b in zip(assembly.weights(tau), assembly.bips)], axis=0)
    assert np.abs(got - want).max() <= 1e-9 * np.linalg.norm(FAR)


@pytest.mark.parametrize("tau", [0.3, 0.5, 0.8])
def test_union_volume_matches_manifold3d(assembly, tau):
    import manifold3d as m3d

    from bipcad.core.manifold import from_manifold, to_manifold

    refs = []
    for ws, comp in zip(assembly.weights(tau), assembly.components):
        ref = minkowski_manifold(list(comp.controls), ws)
        refs.append(to_manifold(np.asarray(ref.vertices) - FAR, np.asarray(ref.faces)))
    ref = trimesh.Trimesh(*from_manifold(m3d.Manifold.batch_boolean(refs, m3d.OpType.Add)))
    ours = assembly.solid(tau)
    assert ours.volume == pytest.approx(ref.volume, rel=1e-9)
    # the parts overlap, so the union is less than their sum
    assert ours.volume < sum(trimesh.Trimesh(*p).volume for p in assembly.part_arrays(tau)) - 1e-3


def test_outside_its_window_a_part_is_its_end_control(assembly):
    first_slab = assembly.bips[1].controls[0]
    parts = assembly.part_arrays(0.2)  # the slab has not started
    assert trimesh.Trimesh(*parts[1]).volume == pytest.approx(first_slab.volume, rel=1e-12)
    assert np.allclose(np.sort(parts[1][0], axis=0), np.sort(first_slab.vertices, axis=0))
    last_post = assembly.bips[0].controls[-1]
    assert trimesh.Trimesh(*assembly.part_arrays(0.9)[0]).volume == pytest.approx(last_post.volume, rel=1e-12)


def test_non_convex_part_uses_the_exact_solid():
    a = Assembly.build([Component([shapes.l_prism(center=FAR), shapes.box(center=FAR)], 0.0, 1.0, "L"),
                        Component([shapes.box(center=FAR + 1), shapes.octahedron(center=FAR + 1)], 0.0, 1.0, "b")])
    assert not a.exact and a.exacts[0] is not a.bips[0] and a.exacts[1] is a.bips[1]
    mesh = a.solid(0.5)
    assert mesh.is_watertight
    d = _directions()
    want = np.max([sum(w * c.support(d) for w, c in zip(ws, b.controls))
                   for ws, b in zip(a.weights(0.5), a.bips)], axis=0)
    assert np.abs((mesh.vertices @ d.T).max(axis=0) - want).max() <= 1e-9 * np.linalg.norm(FAR)


@pytest.mark.parametrize("make, message", [
    (lambda: Component([shapes.box(), shapes.box()], 0.6, 0.4), "0 <= start < end <= 1"),
    (lambda: Component([shapes.box(), shapes.box()], -0.1, 0.5), "0 <= start < end <= 1"),
    (lambda: Component([shapes.box(), shapes.box()], 0.0, 1.2), "0 <= start < end <= 1"),
    (lambda: Component([shapes.box(), shapes.box()], "soon", 1.0), "start must be a number"),
    (lambda: Component([shapes.box(), shapes.box()], 0.0, float("nan")), "end must be a number"),
    (lambda: Component([shapes.box()], name="leg"), "component 'leg': give at least two controls"),
    (lambda: Assembly.build([]), "at least one component"),
    (lambda: Assembly.build([[shapes.box(), shapes.box()]]), "not a bipcad.Component"),
    (lambda: Assembly.build([Component([shapes.box(), shapes.box()], name="leg"),
                             Component([shapes.box(), shapes.box()], name="leg")]), "two components are named"),
])
def test_bad_assemblies_say_what_is_wrong(make, message):
    with pytest.raises(InvalidParameter, match=message):
        make()


def test_frames_and_manifest_of_an_assembly(assembly, tmp_path):
    times = [0.0, 0.3, 0.5, 1.0]
    doc = export_frames(assembly, times, tmp_path / "a", fmt="3mf", progress=False)  # 3MF: full precision
    assert doc["kind"] == "assembly of exact solids"
    assert [c["name"] for c in doc["components"]] == ["post", "slab"]
    assert doc["components"][1]["window"] == [0.4, 1.0]
    man = json.loads((tmp_path / "a" / "frame-manifest.json").read_text())
    for rec, tau in zip(man["frames"], times):
        assert np.allclose(rec["local_t"], assembly.local_times(tau))
        assert all(np.allclose(w, v) for w, v in zip(rec["weights"], assembly.weights(tau)))
        m = trimesh.load(tmp_path / "a" / rec["file"], force="mesh")
        assert m.is_watertight and m.volume == pytest.approx(rec["volume"], rel=1e-12)
        assert rec["volume"] == pytest.approx(assembly.solid(tau).volume, rel=1e-12)
    # parallel frames are the same bytes
    export_frames(assembly, times, tmp_path / "b", fmt="3mf", progress=False, jobs=2)
    for name in os.listdir(tmp_path / "a"):
        if name.endswith(".3mf"):
            assert (tmp_path / "a" / name).read_bytes() == (tmp_path / "b" / name).read_bytes()
    with pytest.raises(InvalidParameter, match="surface"):
        export_frames(assembly, times, tmp_path / "c", progress=False, surface=True)


MODEL = """
from bipcad import shapes
from bipcad.exact.assembly import Component

def components():
    post = [shapes.box((0.5, 0.5, 2.2), center=(40, -25, 13.1)), shapes.octahedron(0.3, center=(40, -25, 13.1)),
            shapes.box((0.5, 0.5, 2.2), center=(40, -25, 13.1))]
    slab = [shapes.box((3, 2, 0.4), center=(40, -25, 14.1)), shapes.box((2, 3, 0.4), center=(40, -25, 14.1))]
    return [Component(post, 0.0, 0.6, "post"), Component(slab, 0.4, 1.0, "slab")]
"""


def test_assembly_model_from_the_command_line(tmp_path, capsys):
    model = tmp_path / "table.py"
    model.write_text(MODEL)
    out = tmp_path / "frames"
    assert main(["morph", str(model), "-t", "0:1:5", "-o", str(out), "-q", "--sheet", str(tmp_path / "s.png"),
                 "--format", "3mf"]) == 0
    said = capsys.readouterr().out
    assert "Assembly of 2 components: post [0, 0.6], slab [0.4, 1]" in said
    assert len([n for n in os.listdir(out) if n.endswith(".3mf")]) == 5
    assert (tmp_path / "s.png").read_bytes()[:4] == b"\x89PNG"
    man = json.loads((out / "frame-manifest.json").read_text())
    assert len(man["frames"]) == 5 and man["frames"][2]["local_t"] == pytest.approx([0.5 / 0.6, 0.1 / 0.6])
    # what only one BIP has is refused in one line, naming the flag
    assert main(["morph", str(model), "-o", str(tmp_path / "x"), "--save", str(tmp_path / "x.bip")]) == 2
    err = capsys.readouterr().err
    assert "--save is for one BIP" in err and "Traceback" not in err
    assert not (tmp_path / "x.bip").exists()
    # an assembly model given where controls are expected
    from bipcad.cli.modelfile import load_model

    with pytest.raises(Exception, match="assembly of parts"):
        load_model(str(model))
    # a broken components() is reported in one line
    model.write_text("from bipcad.exact.assembly import Component\ndef components():\n"
                     "    return [Component([], 0, 1, 'leg')]\n")
    assert main(["morph", str(model), "-o", str(tmp_path / "y")]) == 2
    err = capsys.readouterr().err
    assert "components() failed to run" in err and "give at least two controls" in err
