"""The public API: what ``import bipcad`` gives, the Morph and Basis
protocols, and how plugins and models are found."""
from __future__ import annotations

import os
import pathlib
import subprocess
import sys

import numpy as np
import pytest

import bipcad
from bipcad import shapes
from bipcad.io import registry

from _user_basis import Squared  # a user's own basis (the exporter tests use it too)

ROOT = pathlib.Path(__file__).resolve().parents[1]


def _python(code: str) -> str:
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stderr
    return run.stdout.strip()


def test_import_bipcad_loads_no_kernel_and_no_later_stage():
    out = _python("import sys, bipcad; print(sorted(m for m in ('manifold3d', 'OCP', 'bipcad.decompose', "
                  "'bipcad.exact', 'bipcad.export', 'bipcad.verify', 'bipcad.cli', 'bipcad.plugins', 'bipcad.models') "
                  "if m in sys.modules))")
    assert out == "[]"


def test_subpackages_are_reachable_after_import_bipcad():
    out = _python("import bipcad; print(bipcad.exact.__name__, bipcad.export.__name__, bipcad.verify.__name__, "
                  "bipcad.cli.main.__name__, bipcad.testing.assert_matches_minkowski.__name__, "
                  "bipcad.plugins.__name__, bipcad.models.__name__, bipcad.shapes.box.__name__)")
    assert out.split() == ["bipcad.exact", "bipcad.export", "bipcad.verify", "main", "assert_matches_minkowski",
                           "bipcad.plugins", "bipcad.models", "box"]
    for name in ("core", "io", "cad", "polyhedron", "minkowski", "decompose", "exact", "export", "verify", "cli"):
        assert name in dir(bipcad)


def test_a_name_that_does_not_exist_is_an_attribute_error():
    with pytest.raises(AttributeError, match="no attribute 'nonsense'"):
        bipcad.nonsense  # noqa: B018


def test_top_level_names_are_the_definitions():
    from bipcad.exact.assembly import Assembly, Component
    from bipcad.exact.exact_bip import ExactBIP, solid

    assert bipcad.ExactBIP is ExactBIP and bipcad.solid is solid
    assert bipcad.Assembly is Assembly and bipcad.Component is Component
    assert callable(bipcad.solid)
    for name in bipcad.__all__:
        assert getattr(bipcad, name) is not None, name
    assert (ROOT / "bipcad" / "py.typed").is_file()


def test_solid_at_the_top_level_is_the_exact_frame():
    controls = [shapes.l_prism(center=(3, 1, 2)), shapes.octahedron(center=(-2, 4, 1))]
    exact = bipcad.ExactBIP.build(controls)
    a, b = bipcad.solid(exact, 0.4), exact.solid(0.4)
    assert np.array_equal(a.vertices, b.vertices) and np.array_equal(a.faces, b.faces)
    assert a.is_watertight


def _morphs():
    convex = [shapes.box(center=(3, 2, 1)), shapes.octahedron(center=(-1, 5, 2))]
    bip = bipcad.BIP.build(convex)
    spline = bipcad.BIP.build([*convex, shapes.uv_sphere(center=(2, 2, 6))], basis="bspline", degree=1)
    exact = bipcad.ExactBIP.build([shapes.l_prism(center=(3, 1, 2)), convex[1]])
    table = bipcad.Assembly.build([bipcad.Component(convex, 0.0, 0.6, "a"),
                                   bipcad.Component([shapes.box(center=(9, 0, 0)), shapes.box(center=(9, 3, 0))],
                                                    0.4, 1.0, "b")])
    return {"BIP": bip, "PiecewiseBIP": spline, "ExactBIP": exact, "Assembly": table}


@pytest.mark.parametrize("kind", ["BIP", "PiecewiseBIP", "ExactBIP", "Assembly"])
def test_every_morph_implements_the_protocol(kind):
    morph = _morphs()[kind]
    assert isinstance(morph, bipcad.Morph)
    assert type(morph).__name__ == kind
    lo, hi = morph.domain
    assert lo < hi
    assert all(isinstance(c, bipcad.Polyhedron) for c in morph.controls)
    for t in (lo, 0.5 * (lo + hi), hi):
        v, tri = morph.frame_arrays(t)
        assert v.ndim == 2 and v.shape[1] == 3 and tri.ndim == 2 and tri.shape[1] == 3
        mesh = morph.frame(t)
        assert np.array_equal(mesh.vertices, v) and np.array_equal(mesh.faces, tri)
        assert mesh.is_watertight and mesh.volume > 0  # every one of these is a closed solid
        sv, st = morph.surface_arrays(t)
        assert len(sv) and len(st)
    w = morph.weights(0.5 * (lo + hi))
    total = sum(np.sum(x) for x in w) if kind == "Assembly" else np.sum(w)
    assert total == pytest.approx(len(w) if kind == "Assembly" else 1.0)


def test_a_users_own_basis_is_a_basis_and_builds_a_bip():
    basis = Squared()
    assert isinstance(basis, bipcad.Basis)
    assert bipcad.resolve_basis(basis) is basis
    bip = bipcad.BIP.build([shapes.box(center=(3, 2, 1)), shapes.octahedron(center=(-1, 5, 2))], basis=basis)
    assert np.allclose(bip.weights(0.5), bipcad.bernstein(0.25, 1))
    assert isinstance(bip, bipcad.Morph)
    reference = bipcad.BIP.build(bip.controls)
    assert np.allclose(bip.evaluate(0.5), reference.evaluate(0.25))


def test_plugins_and_models_are_found_by_entry_point():
    assert set(registry.entry_points("bipcad.plugins")) >= {"openscad", "build123d", "cadquery"}
    import bipcad.plugins.openscad as scad

    assert registry.plugin("openscad") is scad
    assert registry.control_reader("part.scad") is scad.load_scad
    assert registry.control_reader("lib.scad:block(1, 2, 3)") is scad.load_scad
    assert registry.control_reader("part.stl") is None
    assert registry.model("demo").__name__ == "bipcad.models.fig4"


def test_the_source_tree_declares_the_same_entry_points(monkeypatch):
    # with the source tree on PYTHONPATH there is no package metadata: the table is read from pyproject.toml
    installed = {g: registry.entry_points(g) for g in ("bipcad.readers", "bipcad.plugins", "bipcad.models")}
    for group, points in installed.items():
        assert registry._from_source_tree(group) == points


def test_an_unknown_plugin_or_model_is_a_clear_error():
    with pytest.raises(bipcad.BipcadError, match="no bipcad plugin named 'fusion'.*openscad"):
        registry.plugin("fusion")
    with pytest.raises(bipcad.BipcadError, match="no bipcad model named 'nope'.*demo"):
        registry.model("nope")


def test_the_source_tree_on_pythonpath_imports_every_plugin(tmp_path):
    # a Dask worker, a reader, a static tool: the tree itself, no install (the editable finder is bypassed
    # with -S plus the dependency folders; bipcad comes from PYTHONPATH)
    import numpy
    import trimesh

    deps = {os.path.dirname(os.path.dirname(m.__file__)) for m in (numpy, trimesh)}
    code = ("import sys; sys.path[:0] = [p for p in sys.argv[1:]]; import bipcad, bipcad.plugins.openscad, "
            "bipcad.models.fig4; from bipcad.io import registry; "
            "print(bipcad.__file__); print(sorted(registry.entry_points('bipcad.plugins')))")
    run = subprocess.run([sys.executable, "-S", "-c", code, str(ROOT), *sorted(deps)], capture_output=True,
                         text=True, cwd=tmp_path, timeout=120)
    assert run.returncode == 0, run.stderr
    where, plugins = run.stdout.strip().splitlines()
    assert where == str(ROOT / "bipcad" / "__init__.py")
    assert plugins == "['build123d', 'cadquery', 'openscad']"


def test_the_version_has_one_source():
    """pyproject.toml reads the version from bipcad/core/version.py; the installed
    package's metadata says the same."""
    import importlib.metadata
    import pathlib
    import tomllib

    import bipcad

    project = tomllib.loads((pathlib.Path(__file__).resolve().parents[1] / "pyproject.toml").read_text())
    assert "version" not in project["project"] and "version" in project["project"]["dynamic"]
    assert project["tool"]["setuptools"]["dynamic"]["version"]["attr"] == "bipcad.core.version.__version__"
    assert importlib.metadata.version("bipcad") == bipcad.__version__
