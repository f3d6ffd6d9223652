"""The tilt of every probe of one threshold search, every check_period, for
docs/performance.md ("Why a probe cannot stop early"): when near-threshold probes reach
their largest tilt.

    python benchmarks/topple_traces.py SPIN PULSE_S [OUT.json]
"""

import json
import sys
import time

from cobra_drake.studies import topple as T


def traces(spin: float, pulse: float) -> dict:
    config, topple = T.load_topple(
        "scenarios/topple_paper.yaml",
        [f"initial.spin_rate={spin}", f"topple.duration={pulse}"],
    )
    out = []
    original = T.KickProbe.probe

    def probe(self, magnitude):
        p = original(self, magnitude)
        kept = [s for s in self.watch.samples if s[0] >= topple.kick_time - 1e-9]
        out.append({"magnitude": magnitude, "toppled": p.toppled, "t_tilt": kept})
        return p

    T.KickProbe.probe = probe
    try:
        start = time.perf_counter()
        r = T.find_threshold(config, topple)
    finally:
        T.KickProbe.probe = original
    return {
        "threshold": r.threshold,
        "below": r.below,
        "wall_s": time.perf_counter() - start,
        "probes": out,
    }


if __name__ == "__main__":
    data = traces(float(sys.argv[1]), float(sys.argv[2]))
    path = (
        sys.argv[3] if len(sys.argv) > 3 else f"out/topple_traces_{sys.argv[1]}_{sys.argv[2]}.json"
    )
    with open(path, "w") as f:
        json.dump(data, f)
    print(path, data["threshold"])
