"""What users look at: glTF morph-target animation, a browser viewer, a
keyframe sheet and STL/3MF frame sequences.

* :func:`bipcad.export.gltf.write_glb` -- one ``.glb`` whose morph targets are
  the controls' referenced points and whose ``weights`` animation is the
  basis, so any glTF viewer's GPU performs the paper's animation;
* :func:`bipcad.export.viewer.write_html` -- one offline HTML file with a
  small WebGL renderer that evaluates ``sum_k w_k(t) p_k`` in its vertex shader;
* :mod:`bipcad.export.notebook` -- the same viewer inline in notebooks (the
  ``_repr_html_`` of BIPs, ExactBIPs, assemblies, polyhedra and exact frames);
* :func:`bipcad.export.sheet.write_sheet` -- a PNG row of flat-shaded frames
  (the paper's Fig. 4), rendered by a numpy z-buffer, and under them the
  volume and bounding size over ``t`` (:mod:`bipcad.export.curves`: exact);
* :func:`bipcad.export.frames.export_frames` -- STL, 3MF or STEP frames of any
  :class:`~bipcad.core.morph.Morph` (its ``frame_arrays(t)``; it builds none),
  a JSON manifest, any ``concurrent.futures.Executor`` or a Dask ``Client``
  (:mod:`bipcad.export.workers`: the morph sent to each worker once, workers
  pinned to their share of the cores: ``docs/distributed.md``; the file bytes
  by :mod:`bipcad.export.meshfiles`), nothing partial left behind; with
  ``plate=`` the frames laid out on build plates (:mod:`bipcad.export.plate`).

The glTF, viewer and sheet take a BIP or PiecewiseBIP, or an
:class:`~bipcad.exact.assembly.Assembly` (several BIPs on one clock: one glTF
node and one viewer part per component, each at its own ``t``; frames are the
union of the parts). Any :class:`~bipcad.core.bases.Basis` works in every
exporter: weights that are not polynomials of a known degree (``degree_on``
None), or that the viewer does not evaluate itself, are sent as keyframes
sampled within ``fit_error`` (:class:`~bipcad.export._common.SampledWeightsWarning`).

Each module is imported on use (``from bipcad.export import gltf``).
"""
__all__ = ["gltf", "viewer", "notebook", "sheet", "frames", "raster", "workers", "meshfiles", "plate", "curves",
           "chart"]
