"""Stage 1, files: mesh readers (arrays out) and the registry of readers
that plugins add to (``.scad`` through the OpenSCAD plugin), offsets files,
and atomic writes (a run's outputs appear together or not at all)."""
