#!/usr/bin/env python3
"""Times scipy.optimize.linear_sum_assignment on the 100×100 matrices of
perception/tests/data/lsap_reference.json, as `stovsg bench graph` times the Rust solver on them
(median of 50 runs each, microseconds). Needs numpy and scipy."""
import json
import statistics
import time

import numpy as np
import scipy
from scipy.optimize import linear_sum_assignment

cases = json.load(open("perception/tests/data/lsap_reference.json"))["cases"]
times = []
for c in cases:
    if c["rows"] == 100 and c["cols"] == 100:
        m = np.array(c["cost"]).reshape(100, 100)
        for _ in range(50):
            t = time.perf_counter()
            linear_sum_assignment(m)
            times.append((time.perf_counter() - t) * 1e6)
print(json.dumps({"scipy": scipy.__version__, "assignment_100_us": statistics.median(times)}))
