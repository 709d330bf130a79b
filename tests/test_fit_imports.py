"""What a first small fit loads: the fit's own modules, not what only large batches (a
thread pool, hence logging) or numpy conveniences (np.unique -> numpy.ma) need."""

from __future__ import annotations

import subprocess
import sys


def test_a_first_small_fit_loads_no_thread_pool_logging_or_masked_arrays(tmp_path):
    code = (
        "import sys, numpy as np, gonio_fit\n"
        "before = set(sys.modules)\n"
        "a = np.array([15.0, 25, 45, 75, 110])\n"
        "lab = np.array([[61.0, 40, 19, 7, 4], [1.0, 2, 3, 4, 5], [-3.0, -2, -1, -1, -1]])\n"
        "gonio_fit.fit(a, lab)\n"
        "gonio_fit.fit_one(a, lab)\n"
        "gonio_fit.fit(a, np.tile(lab, (14, 1, 1)), clamp='shared')\n"
        "print(' '.join(sorted(set(sys.modules) - before)))\n"
    )
    done = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True,
                          text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-2000:]
    loaded = set(done.stdout.split())
    assert "gonio_fit.fit._exact" in loaded
    assert not loaded & {"concurrent.futures", "logging", "numpy.ma", "threading"}, loaded
