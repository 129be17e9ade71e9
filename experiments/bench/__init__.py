"""``redres bench``: how fast, against baselines measured in the same run.

The modules: ``run`` (the command: every section into bench.json), ``timing`` (how a
benchmark is timed), ``loops`` (the workloads the sections share), ``timings`` (the
per-call figures, the OSQP settings, the simulation and the start-up), ``collision``,
``peers`` and ``bus`` (a section each, with its table), ``tables`` (bench.md and
docs/benchmarks.md); ``python -m redres.experiments.bench`` writes the docs' pages.
"""
