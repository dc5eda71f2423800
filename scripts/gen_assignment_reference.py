#!/usr/bin/env python3
"""Writes perception/tests/data/lsap_reference.json: random cost matrices (seeded) and the optimal
assignments scipy.optimize.linear_sum_assignment finds for them, as the reference the Rust solver is
tested against. Needs numpy and scipy (pip install numpy scipy); rerun only to change the set."""
import json

import numpy as np
from scipy.optimize import linear_sum_assignment

rng = np.random.default_rng(20261212)
cases = []
for rows, cols in [(20, 20), (20, 20), (40, 60), (60, 40), (100, 100), (100, 100)]:
    cost = np.round(rng.uniform(0.0, 1.0, size=(rows, cols)), 6)
    r, c = linear_sum_assignment(cost)
    cases.append({
        "rows": rows,
        "cols": cols,
        "cost": [float(x) for x in cost.ravel()],
        "row_ind": [int(x) for x in r],
        "col_ind": [int(x) for x in c],
        "total": float(cost[r, c].sum()),
    })
with open("perception/tests/data/lsap_reference.json", "w") as f:
    json.dump({"generator": "scripts/gen_assignment_reference.py", "scipy": __import__("scipy").__version__, "cases": cases}, f)
