"""The redres application (``redres.experiments``): the command line and the
experiments of the paper.

``cli`` is the ``redres`` command (the console script's entry point); each command's
code is a module (``trace_job``, ``compare``, ``sweep``, ``optimize``, ``drive``,
``robot_sim``, ``diagram_picture``, ``live``) or, where it has grown, a subpackage
(``reproduce``: plan, run, judge, report; ``bench``: the timings, its sections, the
tables); ``engine`` runs jobs on Dask, ``progress`` shows them, ``outputs`` writes
safely, ``plots`` and ``provenance`` serve them all.

It is a client of the library -- ``redres.systems`` (the math and the LeafSystems),
``redres.models`` (robot descriptions and shipped configurations) and
``redres.diagrams`` (the diagram builders and the run loop) -- none of which imports it.
"""
