"""Stage 4, emission: CasADi C for the double and float targets, numpy for the plant,
the controller and firmware from templates, and the package with its manifest.
"""
