"""Stage: the report. A run's log made into what people read and paste: the summary
and its per-second samples (``metrics``), Markdown tables (``tables``), figures
(``figures``), the paper's claims checked against runs (``claims``, ``paper``), CSV and
MATLAB exports (``exports``) and run folders written whole or not at all (``output``).
Reads what the loop recorded; runs nothing.
"""
