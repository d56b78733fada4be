"""Shared test configuration.

The tests must not write into the working directory: Hypothesis keeps no
example database, and its other cache (constants found in the source) goes to
a temporary folder instead of ``./.hypothesis``.
"""
import atexit
import os
import shutil
import tempfile

from hypothesis import HealthCheck, settings
from hypothesis.configuration import set_hypothesis_home_dir

_home = tempfile.mkdtemp(prefix="bipcad-hypothesis-")
set_hypothesis_home_dir(_home)
atexit.register(shutil.rmtree, _home, ignore_errors=True)

# The same examples on every run (CI must not go red on a new random draw); set
# BIPCAD_EXPLORE=1 to draw fresh examples, e.g. BIPCAD_EXPLORE=1 .venv/bin/python -m pytest -q
settings.register_profile(
    "bipcad",
    database=None,
    deadline=None,
    derandomize=not os.environ.get("BIPCAD_EXPLORE"),
    suppress_health_check=[HealthCheck.too_slow],
)
settings.load_profile("bipcad")


# The slow families and the system tools a test needs, by module (marked at collection, below).
# `make test` runs every test; `make test-fast` (the edit loop) deselects these, and what is left
# needs no system package (no openscad, chromium, prusa-slicer or node).
FAMILIES = {
    "slow": "takes long: many seconds a test (exact frames of real parts, references, subprocesses)",
    "corpus": "the real parts of tests/data (corpus.json)",
    "openscad": "runs Debian's openscad (.scad parts, minkowski(), the OpenSCAD library)",
    "browser": "runs headless chromium through node (tests/_node.py)",
    "node": "runs node's glTF validator (tests/_node.py)",
    "slicer": "runs Debian's prusa-slicer",
    "dask": "starts a Dask LocalCluster",
    "readme": "runs the READMEs as written",
    "notebook": "runs a notebook in an ipykernel kernel",
}
MODULE_FAMILIES = {
    "test_agrel_clean.py": ("slow", "browser"),
    "test_cad.py": ("slow",),
    "test_cad_tessellation.py": ("slow",),
    "test_carriers.py": ("slow",),
    "test_cli.py": ("slow", "openscad"),
    "test_convolution.py": ("slow", "corpus", "slicer"),
    "test_corpus.py": ("slow", "corpus", "openscad"),
    "test_decompose.py": ("slow", "corpus", "openscad", "slicer"),
    "test_distributed.py": ("slow", "dask"),
    "test_edit.py": ("slow", "browser"),
    "test_edit_faults.py": ("slow",),
    "test_export_gltf.py": ("node",),
    "test_export_viewer.py": ("slow", "browser", "node"),
    "test_extrusion.py": ("slow", "corpus", "slicer"),
    "test_faults.py": ("slow", "openscad"),
    "test_models.py": ("slow",),
    "test_motion.py": ("node", "browser"),
    "test_notebook.py": ("slow", "notebook", "browser"),
    "test_openscad.py": ("slow", "openscad"),
    "test_pair_convolution.py": ("slow", "corpus", "openscad"),
    "test_plate.py": ("slicer",),
    "test_processes.py": ("slow",),
    "test_readme.py": ("slow", "readme", "openscad", "browser", "slicer"),
    "test_resources.py": ("slow",),
    "test_solid_real.py": ("slow", "corpus", "openscad", "slicer"),
    "test_testing.py": ("openscad",),
    "test_union_boundary.py": ("slow",),
}
TEST_FAMILIES = {  # single tests of otherwise quick modules (the slow ones: 4 s or more each)
    "test_solid.py::test_solid_matches_openscad": ("openscad",),
    "test_solid.py::test_solid_with_a_bspline_basis": ("slow",),
    "test_construct_scale.py::test_sum_is_the_iterated_hull": ("slow",),
    "test_silent.py::test_a_frame_thinner_than_float32_is_refused_not_written_empty": ("slow",),
    "test_silent.py::test_a_model_files_polyhedron_is_checked": ("slow",),
    "test_scale_ingest.py::test_large_icosphere_loads_every_triangle_as_a_face": ("slow",),
    "test_bip_nonconvex.py::test_torus_plus_l": ("slow",),
    "test_bip_nonconvex.py::test_three_controls_l_l_box": ("slow",),
    "test_kernels.py::test_frames_of_both_engines_agree": ("slow",),
    "test_intersect.py::test_timing_printout": ("slow",),
}


def pytest_collection_modifyitems(config, items):
    for item in items:
        names = MODULE_FAMILIES.get(item.path.name, ()) + TEST_FAMILIES.get(f"{item.path.name}::{item.originalname}", ())
        for name in names:
            item.add_marker(name)


def pytest_configure(config):
    # the CAD hosts a test needs (tests/_hosts.py): .ci/hosts runs each host's tests in an environment
    # of that host alone, deselecting the other's with -m; the pinned environment runs them all
    config.addinivalue_line("markers", "build123d: needs build123d (and the build123d plugin)")
    config.addinivalue_line("markers", "cadquery: needs CadQuery (and the CadQuery plugin)")
    for name, what in FAMILIES.items():
        config.addinivalue_line("markers", f"{name}: {what}")
