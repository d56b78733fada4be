"""Stage 1, CAD kernels: OCP B-rep shapes to triangle arrays (OCCT's mesher)
and polygon faces back to B-rep solids. OCP is optional; it is imported
when a function here is first called. What differs between the supported
releases of build123d, CadQuery and OCP is in :mod:`bipcad.cad.compat`."""
