"""Stage 3, numeric (CasADi SX): the base parameters found on sampled regressors, the
recursions the plant's kernels are built from (Newton-Euler, composite rigid body),
regrouped inertias, the RK4 plant step, and the list of kernels with their CasADi
Functions.
"""
