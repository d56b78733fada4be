"""A frame as the union of convex operands with its cells filled: the union and what
rounding leaves of no volume taken away (:mod:`~bipcad.exact.union.frame`), the cells
of its complement found and classified (:mod:`~bipcad.exact.union.cells`) by one
membership test each (:mod:`~bipcad.exact.union.membership`), and walls of no thickness
removed (:mod:`~bipcad.exact.union.sheets`)."""
