"""Sweeps: one config run over a grid of overridden values and many seeds (``fel sweep``, :func:`fel.sweep`).

Named ``sweeps`` (not ``sweep``) because ``fel.sweep`` is the public function: a subpackage of that name would be
bound as the attribute ``fel.sweep`` once imported, and shadow the function.

- :mod:`fel.sweeps.grid`: the grid of ``--grid KEY=V1,V2,...`` options and its points;
- :mod:`fel.sweeps.folder`: the sweep folder, marked, locked and checked before anything runs;
- :mod:`fel.sweeps.report`: ``sweep.csv``, the summary and the figures;
- :mod:`fel.sweeps.cluster`: the Dask cluster, local worker processes or a scheduler's address;
- :mod:`fel.sweeps.sweep`: running the points (locally or on a Dask cluster), resuming.
"""
