"""
Limits of a request that several layers need: below every other module of lowthrust_core.

The spec reader refuses values outside them (`spec`, naming the key), and the solver's own
globalisations respect them (the search over revolutions, `revolution_search`), so they live
here, where both can import them without importing each other.
"""

MIN_REVOLUTIONS = 1e-3
"""Smallest angular range accepted [revolutions]; at 1e-300 the K grid of the integrators
collapses to one point (heyoka: non-monotonic time grid)."""
MAX_REVOLUTIONS = 1000.0
"""Largest angular range accepted [revolutions]. `Solution.summary` samples every degree of
K whatever the outcome: 5.9 s in all with a 1 s budget at 1000 revolutions, more than
120 s (stopped there) at 50000."""
