"""Batches of episodes: evaluation (``evaluate``), where they run (``executors``), the benchmark
(``benchmark``) and its report (``report``), on the statistics of ``stats`` and the figures of
``plots``."""
