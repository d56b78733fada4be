"""Stage 3, the paper's construction: Gaussian maps of the controls, planar
Minkowski sums of coincident faces, the BIP's structure (which features
combine into each face), and the :class:`~bipcad.minkowski.bip.BIP` whose
frames are weighted sums of control points."""
