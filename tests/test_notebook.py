"""Morphs inline in notebooks: a real notebook run headless (nbclient, an ipykernel kernel), its
saved HTML outputs opened in headless Chromium.

A BIP, an ExactBIP, an exact frame (``ExactBIP.solid(t)``, a ``trimesh.Trimesh``), an Assembly
and a build123d ``Morph`` part are each the last expression of a cell; the notebook is executed,
written and read back, and its ``text/html`` outputs are put in a page as a frontend shows them.
In Chromium every output's viewer runs in its sandboxed iframe, makes no request, and draws what
bipcad computes: the silhouette at each t is the CPU mesh's through the page's own camera (for
the ExactBIP: the exact solid's, which its AGREL surface draws as). A morph past the embedding cap
shows the note instead.
"""
from __future__ import annotations

import os
import re
import sys

import nbformat
import numpy as np
import pytest
from nbclient import NotebookClient
from PIL import Image

from bipcad import BIP, ExactBIP, shapes
from bipcad.export._common import project_with
from bipcad.export.raster import coverage

from _assemblies import three_part_assembly
from _node import notebook_shots

TESTS = os.path.dirname(os.path.abspath(__file__))
TIMES = [0.0, 0.5, 1.0]
TAUS = [0.15, 0.5, 0.85]


def _bip():
    return BIP.build([shapes.box((2, 1, 1)), shapes.uv_sphere(1, 12, 6, center=(3, 0, 2)),
                      shapes.cone(1, 2, 12, center=(6, 0, 2))])


def _exact():
    return ExactBIP.build([shapes.l_prism(), shapes.octahedron(center=(4, 0, 0))])


CELLS = [
    f"import sys\nsys.path.insert(0, {TESTS!r})\nimport bipcad\nfrom bipcad import BIP, ExactBIP, shapes\n"
    "print(sys.executable)",
    "bip = BIP.build([shapes.box((2, 1, 1)), shapes.uv_sphere(1, 12, 6, center=(3, 0, 2)),\n"
    "                 shapes.cone(1, 2, 12, center=(6, 0, 2))])\nbip",
    "exact = ExactBIP.build([shapes.l_prism(), shapes.octahedron(center=(4, 0, 0))])\nexact",
    "frame = exact.solid(0.5)\nframe",
    "from _assemblies import three_part_assembly\nthree_part_assembly()",
    "from build123d import Box, Pos, Sphere\nfrom bipcad.plugins.build123d import Morph\n"
    "part = Morph(Box(2, 1, 1), Pos(3, 0, 0) * Sphere(1), t=0.4)\npart",
    "import bipcad.export.notebook as nb\nnb.MAX_INLINE_BYTES = 20000\nbip",
]
PLAN = [TIMES, TIMES, [0.5], TAUS, [0.4]]  # per iframe: the BIP, the ExactBIP, the frame, the assembly, the part


@pytest.fixture(scope="module")
def executed(tmp_path_factory):
    """The notebook run by nbclient in a kernel of this Python, saved and read back, and its
    HTML outputs opened in Chromium."""
    folder = tmp_path_factory.mktemp("notebook")
    nb = nbformat.v4.new_notebook(cells=[nbformat.v4.new_code_cell(c) for c in CELLS])
    with pytest.MonkeyPatch.context() as mp:  # the kernel's own files go under the test's folder too
        for name, sub in (("IPYTHONDIR", "ipython"), ("JUPYTER_RUNTIME_DIR", "runtime"), ("MPLCONFIGDIR", "mpl")):
            mp.setenv(name, str(folder / sub))
        NotebookClient(nb, timeout=600, kernel_name="python3",
                       resources={"metadata": {"path": str(folder)}}).execute()  # its working folder
    nbformat.write(nb, folder / "run.ipynb")
    nb = nbformat.read(folder / "run.ipynb", as_version=4)
    outputs = [[o for o in cell.outputs] for cell in nb.cells]
    htmls = [next((o["data"]["text/html"] for o in outs if o.get("output_type") == "execute_result"
                   and "text/html" in o.get("data", {})), None) for outs in outputs]
    page = folder / "outputs.html"
    page.write_text("<!DOCTYPE html><html><head><meta charset='utf-8'></head><body style='margin:8px'>"
                    + "".join(f"<div class='output' id='out{i}'>{h}</div>" for i, h in enumerate(htmls) if h)
                    + "</body></html>", encoding="utf-8")
    return outputs, htmls, notebook_shots(page, folder, PLAN)


def _mask(path) -> np.ndarray:
    img = np.asarray(Image.open(path).convert("RGB")).astype(int)
    return np.abs(img - 255).max(axis=2) > 48  # white background; the shading never is


def _iou(shot, meshes) -> float:
    m = shot["matrices"]
    view, proj = np.array(m["view"]), np.array(m["proj"])
    gpu = _mask(shot["file"])
    cpu = np.zeros_like(gpu)
    for v, tri in meshes:
        cpu |= coverage(project_with(view, proj, np.asarray(v, float), m["width"], m["height"]), np.asarray(tri),
                        m["width"], m["height"])
    return float((gpu & cpu).sum() / (gpu | cpu).sum())


def test_the_notebook_ran_in_this_python(executed):
    outputs, htmls, _ = executed
    assert [o for outs in outputs for o in outs if o["output_type"] == "error"] == []
    assert outputs[0][0]["text"].strip() == sys.executable
    assert htmls[0] is None and all(h for h in htmls[1:])


def test_outputs_are_self_contained_iframes(executed):
    _, htmls, out = executed
    for h in htmls[1:6]:
        assert h.count("<iframe srcdoc=") == 1 and 'sandbox="allow-scripts allow-downloads"' in h
        assert not re.search(r"https?://|<script[^>]+src=|<link[^>]+href=", h.replace("&quot;", '"'), re.I)
        assert "default-src &#x27;none&#x27;" in h or "default-src &#39;none&#39;" in h
    assert out["iframes"] == 5
    assert out["pageErrors"] == [] and [c for c in out["console"] if "GL Driver Message" not in c] == []
    assert out["requests"] == [out["url"]]  # the page from file://; the viewers ask for nothing
    for frame in out["frames"]:
        assert frame["error"] is None and frame["sandboxed"] and frame["sandbox"] == "allow-scripts allow-downloads"


def test_the_bip_draws_its_frames_with_a_t_slider(executed):
    frame = executed[2]["frames"][0]
    bip = _bip()
    assert frame["info"]["kind"] == "exact convex" and frame["shown"] == ["play", "t", "tval", "reset"]
    for shot in frame["shots"]:
        assert np.allclose(shot["weights"], bip.weights(shot["t"]), atol=1e-12)
        assert _iou(shot, [bip.frame_arrays(shot["t"])]) > 0.95, shot["t"]


def test_the_exact_bip_draws_as_its_exact_solids(executed):
    """The ExactBIP's viewer draws its AGREL surface: the silhouette of the exact solid."""
    frame = executed[2]["frames"][1]
    exact = _exact()
    assert frame["info"]["kind"] == "AGREL surface" and frame["info"]["title"].startswith("ExactBIP")
    assert "t" in frame["shown"]
    for shot in frame["shots"]:
        assert _iou(shot, [exact.solid_arrays(shot["t"])]) > 0.95, shot["t"]


def test_an_exact_frame_displays_as_a_still_solid(executed):
    frame = executed[2]["frames"][2]
    assert frame["info"]["kind"] == "solid" and frame["shown"] == ["reset"]  # no play button, no slider
    (shot,) = frame["shots"]
    assert _iou(shot, [_exact().solid_arrays(0.5)]) > 0.95


def test_the_assembly_draws_every_part_at_its_own_t(executed):
    frame = executed[2]["frames"][3]
    asm = three_part_assembly()
    assert frame["info"]["parts"] == asm.names and frame["info"]["kind"] == "assembly"
    for shot in frame["shots"]:
        meshes = [(b.frame_arrays(float(t))) for b, t in zip(asm.bips, asm.local_times(shot["t"]))]
        assert _iou(shot, meshes) > 0.95, shot["t"]


def test_the_build123d_part_opens_at_its_t(executed):
    """The Morph part's viewer opens at the part's t = 0.4 and draws the part itself there."""
    from build123d import Box, Pos, Sphere

    from bipcad import Polyhedron
    from bipcad.plugins.build123d import Morph

    frame = executed[2]["frames"][4]
    assert frame["opened"] == pytest.approx(0.4) and "t" in frame["shown"]
    part = Polyhedron.from_shape(Morph(Box(2, 1, 1), Pos(3, 0, 0) * Sphere(1), t=0.4))
    assert _iou(frame["shots"][0], [(part.vertices, part.triangles)]) > 0.95


def test_a_morph_past_the_cap_is_a_note(executed):
    _, htmls, _ = executed
    note = htmls[6]
    assert "<iframe" not in note and "too big to embed in a notebook" in note
    assert "0.02 MB bipcad embeds (bipcad.export.notebook.MAX_INLINE_BYTES)" in note
    assert "bipcad.export.viewer.write_html(morph, &quot;morph.html&quot;)" in note


# ------------------------------------------------------------------ in this process
def test_estimate_is_the_page_size_within_a_third():
    """The cap is checked on the estimate before anything is built: it must be close."""
    from bipcad.export.notebook import estimated_bytes
    from bipcad.export.viewer import to_html

    for morph in (_bip(), BIP.build([shapes.box(), shapes.octahedron(center=(3, 0, 0)), shapes.box(center=(6, 0, 0)),
                                     shapes.uv_sphere(center=(9, 0, 0))], basis="bspline", degree=2),
                  three_part_assembly()):
        assert 0.75 < estimated_bytes(morph) / len(to_html(morph)) < 1.33, type(morph).__name__


def test_past_the_cap_every_kind_is_a_note(monkeypatch):
    import bipcad.export.notebook as nb

    monkeypatch.setattr(nb, "MAX_INLINE_BYTES", 20000)
    exact = _exact()
    for obj, how in ((three_part_assembly(), "write_html(morph"), (exact, "write_html(morph"),
                     (exact.solid(0.5), 'mesh.export(&quot;frame.stl&quot;)'), (shapes.torus(), "frame.stl")):
        note = obj._repr_html_() if hasattr(obj, "_repr_html_") else nb.inline_html(obj)
        assert note.startswith('<p class="bipcad-note"') and "too big to embed" in note and how in note


def test_a_morph_the_viewer_cannot_draw_is_a_note_not_a_traceback():
    boxes = [shapes.box((1, 1, 1), center=(2 * i, 0, 0)) for i in range(16)]
    note = BIP.build(boxes)._repr_html_()
    assert "bipcad cannot show this BIP inline: the viewer&#x27;s shader takes at most 15 active controls" in note


def test_a_control_displays_as_a_still_solid():
    h = shapes.torus()._repr_html_()
    assert "<iframe srcdoc=" in h and "&quot;still&quot;:true" in h


def test_without_a_renderer_the_notebook_shows_the_plain_repr(monkeypatch):
    from bipcad.core import display

    monkeypatch.setattr(display, "_RENDERER", None)
    assert _bip()._repr_html_() is None and display.html(shapes.box()) is None


def test_an_ipython_shell_formats_exact_frames_as_solids(tmp_path):
    """``import bipcad`` inside a running IPython gives trimesh meshes an HTML formatter; outside
    one it installs nothing."""
    import subprocess

    code = ("from IPython.core.interactiveshell import InteractiveShell\nshell = InteractiveShell.instance()\n"
            "import bipcad, trimesh\nfrom bipcad.core import display\n"
            "data, _ = shell.display_formatter.format(trimesh.creation.box())\n"
            "print('<iframe srcdoc=' in data['text/html'], 'text/plain' in data)")
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120,
                         env=dict(os.environ, IPYTHONDIR=str(tmp_path / "ipython")))
    assert run.returncode == 0, run.stderr[-2000:]
    assert run.stdout.split() == ["True", "True"]
    run = subprocess.run([sys.executable, "-c", "import bipcad\nfrom bipcad.core import display\n"
                          "print(display.install_ipython_formatter())"], capture_output=True, text=True, timeout=120)
    assert run.stdout.strip() == "False"


def test_every_morph_kind_has_an_inline_viewer():
    spline = BIP.build([shapes.box(), shapes.octahedron(center=(3, 0, 0)), shapes.box(center=(6, 0, 0)),
                        shapes.uv_sphere(center=(9, 0, 0))], basis="bspline", degree=2)
    for morph in (spline, _bip(), _exact(), three_part_assembly()):
        h = morph._repr_html_()
        assert h.startswith('<div class="bipcad-inline"') and h.count("<iframe srcdoc=") == 1, type(morph).__name__
        assert "&quot;still&quot;" not in h  # a slider, not a still solid
