"""The redres application (``redres.experiments``): the command line and the
experiments of the paper (trace jobs, comparisons, sweeps, the reproduction report,
benchmarks, the start-posture optimiser, the live view).

It is a client of the library -- ``redres.systems`` (the math and the LeafSystems),
``redres.models`` (robot descriptions and shipped configurations) and
``redres.diagrams`` (the diagram builders and the run loop) -- none of which imports it.
"""
