"""What users look at: glTF morph-target animation, a browser viewer, a
keyframe sheet and STL/3MF frame sequences.

* :func:`bipcad.export.gltf.write_glb` -- one ``.glb`` whose morph targets are
  the controls' referenced points and whose ``weights`` animation is the
  basis, so any glTF viewer's GPU performs the paper's animation;
* :func:`bipcad.export.viewer.write_html` -- one offline HTML file with a
  small WebGL renderer that evaluates ``sum_k w_k(t) p_k`` in its vertex shader;
* :func:`bipcad.export.sheet.write_sheet` -- a PNG row of flat-shaded frames
  (the paper's Fig. 4), rendered by a numpy z-buffer;
* :func:`bipcad.export.frames.export_frames` -- STL, 3MF or STEP frames, a JSON
  manifest, any ``concurrent.futures.Executor`` or a Dask ``Client`` (the morph
  sent to each worker once, workers pinned to their share of the cores:
  ``docs/distributed.md``), nothing partial left behind.

Each takes a BIP or PiecewiseBIP, or an :class:`~bipcad.exact.assembly.Assembly`
(several BIPs on one clock: one glTF node and one viewer part per component,
each at its own ``t``; frames are the union of the parts).

Each module is imported on use (``from bipcad.export import gltf``).
"""
__all__ = ["gltf", "viewer", "sheet", "frames", "raster"]
