"""A union's boundary built face by face: the carrying faces of convex operands
(:mod:`~bipcad.exact.faces.operands`) cut in 2D, plane by plane, by the operands that
cover them (:mod:`~bipcad.exact.faces.boundary`, its inner loops compiled by numba in
:mod:`~bipcad.exact.faces.kernels`), and the planar regions joined into one closed mesh
(:mod:`~bipcad.exact.faces.regions`)."""
