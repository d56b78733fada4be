"""Frame sequences: deterministic names, the manifest, volumes, 3MF, parallel = serial, all or nothing."""
from __future__ import annotations

import json
import os
from concurrent.futures import ProcessPoolExecutor, ThreadPoolExecutor

import numpy as np
import pytest
import trimesh

from bipcad import BIP, BipcadError, InvalidParameter, bernstein, shapes
from bipcad.export.frames import export_frames, frame_name, manifest_name
from bipcad.exact.exact_bip import ExactBIP

TIMES = [0.0, 0.25, 0.5, 0.75, 1.0]


class FlakyBIP(BIP):
    """A BIP whose frame at t = 0.5 fails (module level, so a process pool can pickle it)."""

    def frame_arrays(self, t):
        if abs(t - 0.5) < 1e-12:
            raise RuntimeError("boom at 0.5")
        return super().frame_arrays(t)


@pytest.fixture(scope="module")
def convex():
    return BIP.build([shapes.box((2, 1, 1)), shapes.uv_sphere(1, 10, 5, center=(3, 0, 2)),
                      shapes.cone(1, 2, 10, center=(6, 0, 2)), shapes.box((1, 1, 2), center=(9, 0, 0))])


@pytest.fixture(scope="module")
def nonconvex():
    return BIP.build([shapes.l_prism(center=(3, 3, 3)), shapes.box(center=(-3, 0, 0))])


def _load(path):
    m = trimesh.load(path)
    return m.to_geometry() if isinstance(m, trimesh.Scene) else m


def test_names_and_manifest(convex, tmp_path):
    doc = export_frames(convex, TIMES, tmp_path, progress=False)
    names = [f"frame_{i:04d}_t{t:.4f}.stl" for i, t in enumerate(TIMES)]
    assert sorted(os.listdir(tmp_path)) == sorted(names + ["frame-manifest.json"])
    assert [frame_name("frame", i, t, "stl") for i, t in enumerate(TIMES)] == names
    on_disk = json.loads((tmp_path / manifest_name("frame")).read_text())
    assert on_disk["format"] == "bipcad-frames" and on_disk["file_format"] == "stl"
    assert on_disk["kind"] == "exact solid" and on_disk["controls"] == ["box", "sphere", "cone", "box"]
    assert on_disk["frames"] == doc["frames"]
    for i, (entry, t) in enumerate(zip(on_disk["frames"], TIMES)):
        assert entry["index"] == i and entry["t"] == t and entry["file"] == names[i]
        assert np.allclose(entry["weights"], bernstein(t, 3), atol=1e-15)
        mesh = convex.mesh(t)
        assert entry["volume"] == pytest.approx(mesh.volume, rel=1e-12)
        assert entry["triangles"] == len(mesh.faces) and entry["watertight"]
        stl = _load(tmp_path / names[i])
        assert stl.is_watertight and stl.volume == pytest.approx(entry["volume"], rel=1e-5)  # float32 STL


def test_nonconvex_frames_are_exact_solids_unless_surface(nonconvex, tmp_path):
    exact = ExactBIP.build(nonconvex.controls)
    doc = export_frames(exact, [0.0, 0.5, 1.0], tmp_path / "exact", fmt="3mf", progress=False)
    for entry in doc["frames"]:
        ref = exact.solid(entry["t"])
        assert entry["watertight"] and entry["volume"] == pytest.approx(ref.volume, rel=1e-9)
        m = _load(tmp_path / "exact" / entry["file"])  # 3MF, read back by trimesh
        assert m.is_watertight and m.volume == pytest.approx(entry["volume"], rel=1e-9)
    assert doc["frames"][0]["volume"] == pytest.approx(nonconvex.controls[0].volume, rel=1e-9)
    surf = export_frames(nonconvex, [0.5], tmp_path / "surface", progress=False, surface=True)
    assert surf["kind"] == "AGREL surface"
    assert surf["frames"][0]["triangles"] == len(nonconvex.mesh(0.5).faces)


def test_an_exactbip_or_a_bip_and_its_exactbip_give_the_same_frames(nonconvex, tmp_path):
    a = export_frames(ExactBIP.build(nonconvex.controls), [0.5], tmp_path / "a", progress=False)
    b = export_frames(nonconvex, [0.5], tmp_path / "b", progress=False, exact=ExactBIP.build(nonconvex.controls))
    assert a["frames"][0]["volume"] == pytest.approx(b["frames"][0]["volume"], rel=1e-12)
    assert a["controls"] == b["controls"] == ["L-prism", "box"]


@pytest.mark.parametrize("fmt", ["stl", "3mf"])
def test_parallel_output_equals_serial(nonconvex, tmp_path, fmt):
    nonconvex = ExactBIP.build(nonconvex.controls)  # the exact solids: what the frames of these controls are
    serial = export_frames(nonconvex, TIMES, tmp_path / "serial", fmt=fmt, progress=False)
    with ProcessPoolExecutor(2) as pool:
        procs = export_frames(nonconvex, TIMES, tmp_path / "procs", fmt=fmt, progress=False, executor=pool)
    with ThreadPoolExecutor(2) as pool:
        threads = export_frames(nonconvex, TIMES, tmp_path / "threads", fmt=fmt, progress=False, executor=pool)
    jobs = export_frames(nonconvex, TIMES, tmp_path / "jobs", fmt=fmt, progress=False, jobs=2)
    for other in ("procs", "threads", "jobs"):
        assert sorted(os.listdir(tmp_path / other)) == sorted(os.listdir(tmp_path / "serial"))
        for name in os.listdir(tmp_path / "serial"):
            assert (tmp_path / other / name).read_bytes() == (tmp_path / "serial" / name).read_bytes(), name
    assert serial["frames"] == procs["frames"] == threads["frames"] == jobs["frames"]


@pytest.mark.parametrize("how", ["serial", "threads", "processes"])
def test_a_failing_frame_leaves_nothing_behind(convex, tmp_path, how):
    flaky = FlakyBIP(convex.controls, convex.basis, convex.span, convex.structure, convex.exact)
    (tmp_path / "keep.txt").write_text("not ours")
    ex = {"serial": None, "threads": ThreadPoolExecutor(2), "processes": ProcessPoolExecutor(2)}[how]
    try:
        with pytest.raises(BipcadError, match=r"frame 2 \(t = 0.5\) failed.*boom at 0.5"):
            export_frames(flaky, TIMES, tmp_path, progress=False, executor=ex)
    finally:
        if ex is not None:
            ex.shutdown()
    assert os.listdir(tmp_path) == ["keep.txt"]


def test_a_failing_forced_export_keeps_the_earlier_files(convex, tmp_path):
    export_frames(convex, TIMES, tmp_path, progress=False)
    before = {n: (tmp_path / n).read_bytes() for n in os.listdir(tmp_path)}
    flaky = FlakyBIP(convex.controls, convex.basis, convex.span, convex.structure, convex.exact)
    with pytest.raises(BipcadError):
        export_frames(flaky, [0.1, 0.5], tmp_path, progress=False, force=True)
    assert {n: (tmp_path / n).read_bytes() for n in os.listdir(tmp_path)} == before


def test_no_overwrite_without_force_and_t_checked_first(convex, tmp_path):
    export_frames(convex, [0.5], tmp_path, progress=False)
    first = (tmp_path / "frame_0000_t0.5000.stl").read_bytes()
    with pytest.raises(BipcadError, match="already exists"):
        export_frames(convex, [0.5], tmp_path, progress=False)
    with pytest.raises(InvalidParameter, match="outside the Bezier domain"):
        export_frames(convex, [0.5, 1.5], tmp_path / "new", progress=False)
    assert not (tmp_path / "new").exists()
    with pytest.raises(InvalidParameter, match="unknown frame format"):
        export_frames(convex, [0.5], tmp_path / "new", fmt="obj", progress=False)
    export_frames(convex, [0.5], tmp_path, progress=False, force=True)
    assert (tmp_path / "frame_0000_t0.5000.stl").read_bytes() == first  # deterministic bytes


def test_progress_bar_on_stderr(convex, tmp_path, capsys):
    export_frames(convex, [0.2, 0.4], tmp_path, progress=True, manifest=False)
    err = capsys.readouterr().err
    assert "frames" in err and "2/2" in err
    assert not (tmp_path / manifest_name("frame")).exists()


def test_cli_morph_formats_jobs_and_views(tmp_path, capsys):
    from bipcad.cli import main

    paths = []
    for i, c in enumerate([shapes.box(center=(4, 0, 0)), shapes.octahedron(center=(0, 4, 0))]):
        paths.append(str(tmp_path / f"c{i}.stl"))
        c.to_trimesh().export(paths[-1])
    out = tmp_path / "out"
    argv = ["morph", *paths, "-t", "0:1:3", "-o", str(out), "-q", "--format", "3mf", "--jobs", "2",
            "--glb", str(tmp_path / "m.glb"), "--html", str(tmp_path / "m.html"), "--sheet", str(tmp_path / "m.png")]
    assert main(argv) == 0
    said = capsys.readouterr().out
    assert "wrote 3 3MF frames" in said
    assert sorted(os.listdir(out)) == ["frame-manifest.json"] + [frame_name("frame", i, t, "3mf")
                                                                 for i, t in enumerate([0, 0.5, 1])]
    for n in ("m.glb", "m.html", "m.png"):
        assert (tmp_path / n).stat().st_size > 0 and str(tmp_path / n) in said
    assert main(argv) == 2  # no silent overwrite
    assert main(argv[:-6] + ["--jobs", "0", "--force"]) == 2


def test_written_files_get_ordinary_permissions(convex, tmp_path):
    from bipcad.export.gltf import write_glb

    old = os.umask(0o022)
    try:
        doc = export_frames(convex, [0.0, 1.0], tmp_path, progress=False)
        write_glb(convex, tmp_path / "m.glb")
    finally:
        os.umask(old)
    for path in [*doc["files"], doc["manifest"], tmp_path / "m.glb"]:
        assert os.stat(path).st_mode & 0o777 == 0o644  # like any new file, not mkstemp's 0600


def _dead_pid() -> int:
    import subprocess
    import sys

    proc = subprocess.Popen([sys.executable, "-c", "pass"])
    proc.wait()
    return proc.pid


def test_an_export_locks_its_folder_and_stages_beside_it(convex, tmp_path):
    from bipcad.io.transactions import Busy, Transaction

    with Transaction() as other:
        other.folder(tmp_path)
        with pytest.raises(Busy, match=rf"{tmp_path}: another bipcad run \(pid {os.getpid()}\) is writing there; "
                                       r"wait for it to finish"):
            export_frames(convex, TIMES, tmp_path, progress=False)
    assert os.listdir(tmp_path) == []  # the lock went with its transaction
    dead = tmp_path / f".bipcad-staging-{_dead_pid()}-abcdefgh"
    dead.mkdir()
    (dead / "frame_0000_t0.0000.stl").write_bytes(b"half")
    alive = tmp_path / f".bipcad-staging-{os.getppid()}-abcdefgh"  # a live process's: not ours to remove
    alive.mkdir()
    export_frames(convex, TIMES, tmp_path, progress=False)
    assert sorted(os.listdir(tmp_path)) == sorted([alive.name, "frame-manifest.json"] +
                                                  [frame_name("frame", i, t, "stl") for i, t in enumerate(TIMES)])


def test_force_replaces_the_frame_set_the_manifest_lists(convex, tmp_path):
    out = tmp_path / "frames"
    export_frames(convex, TIMES, out, progress=False)
    (out / "frame_notes.txt").write_text("mine, not listed")
    doc = export_frames(convex, [0.0, 0.3], out, fmt="3mf", progress=False, force=True)
    listed = [f["file"] for f in doc["frames"]]
    assert listed == ["frame_0000_t0.0000.3mf", "frame_0001_t0.3000.3mf"]
    assert sorted(os.listdir(out)) == sorted(listed + ["frame-manifest.json", "frame_notes.txt"])
    # a manifest that lists a path outside the folder removes nothing there
    manifest = json.loads((out / "frame-manifest.json").read_text())
    manifest["frames"].append({"file": "../outside.stl"})
    (out / "frame-manifest.json").write_text(json.dumps(manifest))
    (tmp_path / "outside.stl").write_text("keep")
    export_frames(convex, [0.0], out, progress=False, force=True)
    assert (tmp_path / "outside.stl").read_text() == "keep"
    assert sorted(os.listdir(out)) == ["frame-manifest.json", "frame_0000_t0.0000.stl", "frame_notes.txt"]


def test_controls_are_refused_with_what_to_pass(nonconvex, tmp_path):
    with pytest.raises(InvalidParameter, match=r"not a sequence of controls.*bipcad\.BIP\.build\(controls\).*"
                                               r"bipcad\.ExactBIP\.build\(controls\)"):
        export_frames(nonconvex.controls, [0.5], tmp_path / "controls", progress=False)
    with pytest.raises(InvalidParameter, match=r"AGREL display surface.*ExactBIP\.build.*surface=True"):
        export_frames(nonconvex, [0.5], tmp_path / "agrel", progress=False)
    with pytest.raises(InvalidParameter, match="takes a Morph"):
        export_frames("frames.stl", [0.5], tmp_path / "text", progress=False)
    assert not any((tmp_path / n).exists() for n in ("controls", "agrel", "text"))


def test_a_users_own_basis_and_morph(convex, tmp_path):
    from _user_basis import Squared

    bip = BIP.build(convex.controls, basis=Squared())
    doc = export_frames(bip, TIMES, tmp_path / "squared", fmt="3mf", progress=False)
    assert doc["basis"] == {"name": "squared"}
    for entry, t in zip(doc["frames"], TIMES):
        assert np.allclose(entry["weights"], bip.basis.weights(t, 4), rtol=0, atol=1e-15)
        assert np.allclose(entry["weights"], bernstein(t**2, 3), rtol=0, atol=1e-15)
        assert entry["volume"] == pytest.approx(convex.mesh(t**2).volume, rel=1e-9)

    class Shrinking:  # any object with the Morph members: a box that shrinks with t
        controls = convex.controls[:1]
        domain = (0.0, 1.0)

        def weights(self, t):
            return np.array([1.0])

        def frame_arrays(self, t):
            return convex.controls[0].vertices * (1.0 - 0.5 * t), convex.controls[0].triangles

        surface_arrays = frame_arrays

        def frame(self, t):
            return trimesh.Trimesh(*self.frame_arrays(t), process=False)

    doc = export_frames(Shrinking(), [0.0, 1.0], tmp_path / "own", progress=False)
    assert doc["kind"] == "exact solid" and doc["basis"] is None and doc["controls"] == ["box"]
    assert doc["frames"][1]["volume"] == pytest.approx(convex.controls[0].volume / 8, rel=1e-6)
    with pytest.raises(InvalidParameter, match=r"t = 2 is outside the morph's domain \[0, 1\]"):
        export_frames(Shrinking(), [2.0], tmp_path / "outside", progress=False)
