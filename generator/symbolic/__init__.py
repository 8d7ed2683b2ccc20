"""Stage 2, the symbolic model (SymPy only): frames, forward kinematics, J, J_dot, Y_k,
and the Slotine-Li recursion that gives M, C, G, F and the standard-parameter regressor.
"""
