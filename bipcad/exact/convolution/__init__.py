"""Frames from the convolution of facets, no convex pieces: one non-convex control among
convex ones, an operand per triangle (:mod:`~bipcad.exact.convolution.one_part`, its
operands in :mod:`~bipcad.exact.convolution.triangle_operands`), and two non-convex parts
through their reduced convolution (:mod:`~bipcad.exact.convolution.two_parts`: the pairs
of features in :mod:`~bipcad.exact.convolution.pair_features`, the sums of parallel flat
faces in :mod:`~bipcad.exact.convolution.pair_slabs`)."""
