"""Stage 3, numeric (CasADi SX): the base parameters found on sampled regressors, the
recursions the plant's kernels are built from (Newton-Euler, composite rigid body),
regrouped inertias, the plant's forward-dynamics kernel that the Runge-Kutta stage loops
of contract.integration's methods (RK4, Dormand-Prince 5, Butcher 6) run over, and the
list of kernels with their CasADi Functions.
"""
