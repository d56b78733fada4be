"""Stage 4, exact frames of non-convex controls: convex decomposition, the
piece combinations that can reach the boundary, their union (manifold3d),
cavity classification, :class:`~bipcad.exact.exact_bip.ExactBIP` and
:class:`~bipcad.exact.assembly.Assembly` (several BIPs on one clock)."""
