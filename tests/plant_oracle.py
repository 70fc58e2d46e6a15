"""The oracle (tests/elastica_reference.py) as the plant tests use it: the three stiffness
models, the fast interpolant of the exact elastica that the dynamics use, and the suspension with
the paper's (default) parameters.
"""

import elastica_reference as ref

MODELS = (ref.EXACT, ref.RATIONAL_FIT, ref.LINEAR)
FAST_EXACT = ref.FastExact(u_max=0.6)


def suspension(model: int) -> ref.Suspension:
    """The oracle's suspension with the paper's (default) parameters."""
    return ref.Suspension(model=model, fast=FAST_EXACT)
