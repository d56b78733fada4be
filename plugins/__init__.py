"""Integrations that live in another tool's world (installed as ``bipcad.plugins``).

Each one sits in its own sub-package, written in its host's idiom, and is
imported only when used, so a missing host tool fails only there.
"""
