"""Stage 1, CAD kernels: OCP B-rep shapes to triangle arrays (OCCT's mesher)
and polygon faces back to B-rep solids. OCP is optional; it is imported
when a function here is first called."""
