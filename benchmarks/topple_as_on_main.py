"""Topple cases for bench_topple_speed's map: a module of its own so that the sweep's
spawned worker processes can import the case functions by name."""

from cobra_drake.studies import sweeps
from cobra_drake.studies.topple import find_threshold


def _timed(case: dict, **options) -> dict:
    """`sweeps.run_case` with the search's costs (the build and the run up to the kick,
    then every probe's wall and CPU time) added to the result as "costs"."""
    costs = {}

    def find(*args, **kwargs):
        result = find_threshold(*args, **kwargs, **options)
        costs.update(result.costs)
        return result

    sweeps.find_threshold = find
    record = sweeps.run_case(case)
    if record.get("result") is not None:
        record["result"]["costs"] = costs
    return record


def mains_case(case: dict) -> dict:
    """No seed (the cases carry topple.seed_from_neighbours=false), and the probes
    sample the spin and integrate the kick force to the end, as on main: the same
    thresholds and probes, at main's cost."""
    return _timed(case, spin_in_probes=True)


def timed_case(case: dict) -> dict:
    """The case as the workbench runs it now, with its costs."""
    return _timed(case)
