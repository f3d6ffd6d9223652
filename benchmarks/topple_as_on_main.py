"""A topple case searched as on main, for bench_topple's map: a module of its own so
that the sweep's spawned worker processes can import it by name."""

import functools

from cobra_drake.studies import sweeps
from cobra_drake.studies.topple import find_threshold


def mains_case(case: dict) -> dict:
    """No seed (the cases carry topple.seed_from_neighbours=false), and the probes
    sample the spin and integrate the kick force to the end, as on main: the same
    thresholds and probes, at main's cost."""
    sweeps.find_threshold = functools.partial(find_threshold, spin_in_probes=True)
    return sweeps.run_case(case)
