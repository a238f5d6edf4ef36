"""The paper's Table I and Table II, copied from its text (Chou, Yoon, Sankaranarayanan, IROS 2020).

Table I: accuracy at epsilon = 0.3, keyed ``(horizon_s, trajectory_type, distance_m)`` ->
``(reachability, sampling)``; distance 0 is the COLLISION row, every other distance SAFE.
Table II: seconds; precompute ``(horizon_s, degree)`` -> (calculations, average s per
calculation); real-time prediction ``horizon_s`` -> (reachability, sampling).
"""

from __future__ import annotations

_DISTANCES = (0, 10, 20, 50, 70, 100, 200)
_ROWS = {
    (2, "straight"): ((1.0, 0.69), (1.0, 1.0), (1.0, 1.0), (1.0, 1.0), (1.0, 1.0), (1.0, 1.0), (1.0, 1.0)),
    (2, "curved"): ((1.0, 0.42), (1.0, 1.0), (1.0, 1.0), (1.0, 1.0), (1.0, 1.0), (1.0, 1.0), (1.0, 1.0)),
    (4, "straight"): ((1.0, 0.1), (0.0, 1.0), (0.66, 1.0), (1.0, 1.0), (1.0, 1.0), (1.0, 1.0), (1.0, 1.0)),
    (4, "curved"): ((1.0, 0.11), (0.01, 1.0), (0.42, 1.0), (1.0, 1.0), (1.0, 1.0), (1.0, 1.0), (1.0, 1.0)),
    (6, "straight"): ((1.0, 0.03), (0.0, 0.98), (0.0, 1.0), (0.0, 1.0), (0.5, 1.0), (1.0, 1.0), (1.0, 1.0)),
    (6, "curved"): ((1.0, 0.05), (0.0, 1.0), (0.0, 1.0), (0.01, 1.0), (0.5, 1.0), (0.8, 1.0), (1.0, 1.0)),
}

#: ``(horizon_s, type, distance_m) -> (reach accuracy, sampling accuracy)``
TABLE1: dict[tuple[float, str, float], tuple[float, float]] = {
    (float(h), kind, float(d)): values for (h, kind), row in _ROWS.items() for d, values in zip(_DISTANCES, row)}

#: ``(horizon_s, degree) -> (number of calculations, average seconds per calculation)``
TABLE2_PRECOMPUTE: dict[tuple[float, int], tuple[int, float]] = {
    (2.0, 1): (5600, 1.0), (2.0, 2): (5600, 1.1),
    (4.0, 1): (5600, 2.3), (4.0, 2): (5600, 5.4),
    (6.0, 1): (5600, 3.5), (6.0, 2): (5600, 13.7),
}
#: ``horizon_s -> (reach seconds, sampling seconds)`` per prediction (Matlab, 2.6 GHz i7 laptop)
TABLE2_PREDICTION: dict[float, tuple[float, float]] = {2.0: (0.1026, 0.4066), 4.0: (0.1031, 0.4312),
                                                       6.0: (0.1036, 0.5251)}
#: the paper's whole precomputation: 25 cores, within 4 hours
PRECOMPUTE_TOTAL = {"cores": 25, "hours": 4.0, "tool": "Flow* (C++)"}
