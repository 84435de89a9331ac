"""
The search over revolutions as first written (a prototype for bench/compare.py).

Every step of the walk starts with a propagation with variational equations at its start
point and takes the continuation's first step in tau (solver.initial_step), instead of
starting from the last step's Jacobian and trying the whole step. Used with
`bench/compare.py --base-patch` (docs/benchmarks.md).
"""

from lowthrust_core import revolution_search

revolution_search.Point.start = lambda self, k_final: None
