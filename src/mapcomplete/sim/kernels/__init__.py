"""Compiled inner loops of the simulator (numba, ``cache=True``), by concern.

* :mod:`.raycast` — the grid walk and the lidar's beams in the full map;
* :mod:`.mapping` — the log-odds update of a scan and the book-keeping kept in step with it
  (known box and counters, inflation, the planner's block counts and flags, frontier mask);
* :mod:`.frontiers` — frontier mask, grouping, size and blacklist filter, goal cells;
* :mod:`.planning` — wavefront, frontier distances, descent, shortcuts, waypoints and the
  motion model's queries;
* :mod:`.mapdiff` — model-image differences for the baseline rule;
* :mod:`.common` — shared constants; :mod:`._cache` — one cache stamp for all of them.

Conventions: positions are in *cell units* of the grid frame (``u = x_local /
resolution`` along columns, ``v = y_local / resolution`` along rows), so cell
``(row, col)`` covers ``[col, col+1) x [row, row+1)``. Cell state values are the
:class:`~mapcomplete.grid.Cell` integers (:mod:`.common`).

The kernels of the explorer's hot path do less work than the plain versions they replaced
(no full-map passes, no per-call full-size allocations) and reproduce them bit for bit; the
plain versions that only tests use live in ``tests/sim_reference.py``, and
``tests/data/sim_regression.json`` checks whole runs.

This package imports none of its modules: import the one you need.
"""
