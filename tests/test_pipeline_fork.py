"""A big batch fitted (and its document written) in several processes -- this one and
forks of it -- gives the same numbers, bit for bit, as one process; failed children,
thread checks."""

from __future__ import annotations

import subprocess
import sys
import textwrap
import threading

import numpy as np

from gonio_fit import _fork, pipeline

# Run in a fresh process: forking the test process (JAX and other threads running) is
# exactly what the pipeline refuses to do.
SCRIPT = textwrap.dedent("""
    import os
    import numpy as np
    from gonio_fit import _fork, pipeline
    from gonio_fit.fit import fit

    KEYS = ("face", "flop", "theta_c_deg", "A", "B", "C", "rss", "status")

    def same(a, b):
        for k in KEYS:
            x, y = np.asarray(a[k]), np.asarray(b[k])
            assert x.shape == y.shape and np.array_equal(x, y), k
            if x.dtype.kind == "f":
                assert np.array_equal(np.signbit(x), np.signbit(y)), k

    rng = np.random.default_rng(5)
    S = 1200
    angles = np.tile(np.array([15.0, 25.0, 45.0, 75.0, 110.0]), (S, 1))
    ragged = angles + rng.uniform(0, 4, (S, 5)).round(1) * (np.arange(S) % 3 == 0)[:, None]
    lab = rng.normal([60, 5, -10], [20, 15, 15], (S, 5, 3)).transpose(0, 2, 1).copy()
    lab[::11] = lab[::11, :, :1] + np.linspace(0, 1e-9, 5)  # near-flat curves
    weights = np.ones((S, 3, 5))
    weights[::7, :, 3] = 0.0
    cases = [(angles[:, None], weights, "per-channel"), (ragged[:, None], weights, "per-channel"),
             (ragged, weights, "shared")]
    real_start = _fork.start
    for theta, w, clamp in cases:
        one = fit(theta, lab, weights=w, clamp=clamp)
        for workers in (2, 3):
            _fork.workers = lambda count, per, n=workers: n
            same(pipeline.fit_batch(theta, lab, w, clamp, 180.0), vars(one))
    # A child that dies without a result: its part is fitted here, the same numbers.
    _fork.start = lambda fn, *args: real_start(lambda *a: os._exit(3), *args)
    same(pipeline.fit_batch(ragged[:, None], lab, weights, "per-channel", 180.0),
         vars(fit(ragged[:, None], lab, weights=weights)))
    _fork.start = real_start
    # The kernel's thread pool running here (it did the reference fits): still the same.
    assert any(t.name.startswith("gonio-fit") for t in __import__("threading").enumerate())
    same(pipeline.fit_batch(ragged[:, None], lab, weights, "per-channel", 180.0),
         vars(fit(ragged[:, None], lab, weights=weights)))
    # The document: the same text from one process and from several; the first
    # non-finite sample named either way (here in a child's part).
    import dataclasses
    from gonio_fit.io import document
    from gonio_fit.io.readers import Measurement
    n = 30
    ms = [Measurement(name=f"S{i}", source="x.csv", illumination_deg=45.0, illuminant="D65",
                      observer="10", aspecular_deg=np.array([15.0, 45.0, 110.0]),
                      lab=lab[i, :, :3].T.copy(), replicate=np.ones(3, int), timestamps=("",) * 3,
                      source_rows=("line 2", "line 3", "line 4")) for i in range(n)]
    samples = pipeline.fit_measurements(ms)
    _fork.workers = lambda count, per: 1
    serial = document.dumps(samples)
    for workers in (2, 3):
        _fork.workers = lambda count, per, n=workers: n
        assert document.dumps(samples) == serial
    # Fits, packing and document lines in the same parts: the same samples and text.
    lines = [document.sample_line(s) for s in samples]
    huge = dataclasses.replace(ms[7], lab=ms[7].lab * 1e300)  # its fit overflows: skipped
    odd = dataclasses.replace(ms[21], texture={"all": {"graininess": float("nan")}})
    for workers in (1, 2, 3):
        _fork.workers = lambda count, per, n=workers: n
        got, text = pipeline.fit_document(ms)
        # A child's samples come back as fits, built here on first access; the summary
        # fields (briefs) the same before that as the samples'.
        assert isinstance(got, pipeline.FittedSamples) == (workers > 1)
        assert pipeline.briefs(got) == pipeline.briefs(samples)
        assert text == serial and [document.sample_line(s) for s in got] == lines
        assert got[-3:] == samples[-3:] and list(got) == samples
        skipped = []
        got, text = pipeline.fit_document(ms[:7] + [huge] + ms[8:], keep_going=True,
                                          on_skip=skipped.append)
        assert len(skipped) == 1 and "'S7'" in skipped[0] and len(got) == n - 1
        assert text == document.dumps(got)
        try:
            pipeline.fit_document(ms[:21] + [odd] + ms[22:])
        except ValueError as exc:
            assert "'S21'" in str(exc), exc
        else:
            raise AssertionError("a NaN was written")
    bad = list(samples)
    bad[25] = dataclasses.replace(bad[25], extra={**bad[25].extra, "x": float("nan")})
    bad[28] = dataclasses.replace(bad[28], fit_rms_delta_e00=float("inf"))
    try:
        document.dumps(bad)
    except ValueError as exc:
        assert "'S25'" in str(exc), exc
    else:
        raise AssertionError("a NaN was written")
    print("same")
""")


def test_forked_parts_equal_one_call_bit_for_bit():
    done = subprocess.run([sys.executable, "-c", SCRIPT], capture_output=True, text=True,
                          timeout=600)
    assert done.returncode == 0, done.stderr[-3000:]
    assert done.stdout.strip() == "same"


def test_no_fork_for_small_batches_or_beside_other_threads():
    assert _fork.workers(pipeline.FORK_MIN_SAMPLES - 1, pipeline.FORK_MIN_SAMPLES) == 1
    stop = threading.Event()
    other = threading.Thread(target=stop.wait, name="someone-else")
    other.start()
    try:
        assert _fork.workers(100, 1) == 1
    finally:
        stop.set()
        other.join()


def test_small_batch_is_one_fit_call(monkeypatch):
    import importlib

    fit_module = importlib.import_module("gonio_fit.fit")
    calls = []
    real = fit_module.fit
    monkeypatch.setattr(fit_module, "fit", lambda *a, **k: calls.append(1) or real(*a, **k))
    theta = np.tile(np.array([15.0, 45.0, 110.0]), (4, 1, 1))
    out = pipeline.fit_batch(theta, np.ones((4, 3, 3)), np.ones((4, 3, 3)), "per-channel", 180.0)
    assert calls == [1] and out["status"].shape == (4, 3)
