"""Stage 4, exact frames of non-convex controls: the piece combinations that can
reach the boundary (:mod:`~bipcad.exact.select`), their union with its cavities
classified (:mod:`~bipcad.exact.union`), a union's boundary built face by face
(:mod:`~bipcad.exact.faces`), frames from the convolution of facets with no pieces
(:mod:`~bipcad.exact.convolution`), and the front: :class:`~bipcad.exact.exact_bip.ExactBIP`
and :class:`~bipcad.exact.assembly.Assembly` (several BIPs on one clock). The convex
pieces come from the stage below, :mod:`bipcad.decompose`."""
