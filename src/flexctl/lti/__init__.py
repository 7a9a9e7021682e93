"""LTI helpers: input normalisation (:mod:`.convert`), responses from roots and residues
(:mod:`.responses`) and frequency responses / margins on top of python-control (:mod:`.frequency`).

Import the sub-modules explicitly.
"""
