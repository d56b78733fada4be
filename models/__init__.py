"""Parametric models of the paper's figures (installed as ``bipcad.models``)."""
