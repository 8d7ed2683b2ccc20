"""Stage 5, verification: a written package checked kernel by kernel against models
built independently of it (``codegen verify``).
"""
