"""Stage 2, the symbolic model (SymPy, with SymEngine for the recursions' heavy
algebra; no CasADi, no templates): frames, forward kinematics, J, J_dot, Y_k, the
Slotine-Li recursion that gives M, C, G, F and the standard-parameter regressor, and the
arm's true values (``truth``).
"""
