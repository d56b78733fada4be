"""Which piece combinations can reach the boundary of ``S(t)`` and which of their faces
can carry it: the combinations and plateaus (:mod:`~bipcad.exact.select.combinations`),
the carrying faces and the operands a frame can leave out
(:mod:`~bipcad.exact.select.carriers`), and what a build will cost, told before it runs
(:mod:`~bipcad.exact.select.estimate`)."""
