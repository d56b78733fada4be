"""Stage 3, exact convex decomposition: a non-convex control cut into convex pieces
whose union is the control (:func:`~bipcad.decompose.convex.convex_pieces`): cuts
through reflex edges and face planes (:mod:`~bipcad.decompose.cuts`), star cones
(:mod:`~bipcad.decompose.star`), neighbours merged back where their union is convex
(:mod:`~bipcad.decompose.merge`), each part made a convex piece
(:mod:`~bipcad.decompose.piece`), and the bumps of rounding an error names
(:mod:`~bipcad.decompose.bumps`). It imports only core and polyhedron."""
