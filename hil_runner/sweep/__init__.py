"""Stage: robustness sweeps. Many SIL runs of one scenario with some of its numbers
varied (payload, estimate errors, sensor noise, gains): the plan (``plan``: every run's
values and noise seed drawn up front from one seed), the runs in this process, local
processes or on a Dask cluster (``execute``: each one ``hil_runner.runs.run``), and
the table, rates and figures of the result (``report``).

    hil-run sweep --controller rv,rvs --vary payload=0:0.3 --vary alpha=1:30:log \\
        --samples 200 --seed 1 --out runs/payload-alpha

Reproducible by construction: every run is deterministic and the table is sorted by
(sample, controller) and holds no timings, so the same seed gives the same table
whether the runs execute in one process, a process pool or on a Dask cluster. RV and
RVS of one sample see the same values (a paired comparison).
"""
