"""The benchmark's sections, one module each; ``bench/run.py`` runs them in the order of its registry.

A section module exposes

``NAME``
    The section's name: its key in the JSON, its ``--only`` name and the first column of the table.
``FIGURES``
    The headline figures (top-level JSON keys, read by ``scripts/update_readme.py``) it sets; a
    tuple, possibly empty. Setting a key not listed there is an error of the runner.
``run(quick: bool, out: Output) -> dict``
    Measures and returns the section's detail dict (stored under ``NAME`` in the JSON). Headline
    figures, table rows and details left out on purpose go to ``out`` (:class:`common.Output`):
    ``out.figure(key, value)``, ``out.row(name, value, unit)``, ``out.skip(key)``. A detail dict
    with an ``"error"`` key marks the section failed, as does an exception (the runner records it
    and goes on with the next section).

Sections never share state: each loads the parameters itself and leases its own ROS domain for
every graph it starts (see :mod:`sections.rosgraph`).
"""
