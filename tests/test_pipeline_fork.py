"""A big batch fitted (and its document written) in several processes -- this one and
forks of it -- gives the same numbers, bit for bit, as one process; failed children,
thread checks."""

from __future__ import annotations

import subprocess
import sys
import textwrap
import threading

import numpy as np
import pytest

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
        # The samples come back as fits (a child's too), built on first access; the
        # summary fields (briefs) the same before that as the samples'.
        assert isinstance(got, pipeline.FittedSamples)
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


def test_read_pool_workers_fork_no_more():
    """The read pool has a process per core: a worker reading a big CxF file must not
    fork one more per core (in a plain fork it would: it runs one thread)."""
    import functools

    with pipeline._pool(2) as pool:
        assert list(pool.map(functools.partial(_fork.workers, 10**9), [1, 1])) == [1, 1]


def test_small_batch_is_one_fit_call(monkeypatch):
    import importlib

    fit_module = importlib.import_module("gonio_fit.fit")
    calls = []
    real = fit_module.fit
    monkeypatch.setattr(fit_module, "fit", lambda *a, **k: calls.append(1) or real(*a, **k))
    theta = np.tile(np.array([15.0, 45.0, 110.0]), (4, 1, 1))
    out = pipeline.fit_batch(theta, np.ones((4, 3, 3)), np.ones((4, 3, 3)), "per-channel", 180.0)
    assert calls == [1] and out["status"].shape == (4, 3)


# A big plain CSV read, fitted and written in parts (pipeline.fit_file_document), in a
# fresh process for the same reason; every case where a part needs the whole file.
SPLIT = textwrap.dedent("""
    import os, sys, threading
    import numpy as np
    from gonio_fit import _fork, pipeline
    from gonio_fit.io import document
    from gonio_fit.io.readers import generic

    generic.PLAIN_MIN_BYTES = 1  # (a small file read as a big one is, to keep this short)
    rng = np.random.default_rng(3)
    ROWS = [f"S{s:05d},45as{a:g},{60 - a / 4 + L:.3f},{A:.3f},{B:.3f}\\n" for s in range(900)
            for _ in range(1 + s % 3) for a in (15, 25, 45, 75, 110)
            for L, A, B in [rng.uniform(-20, 20, 3)]]
    real_workers, _fork.workers = _fork.workers, lambda count, per: 2

    def csv(name, edit=lambda rows: rows):
        path = os.path.join(sys.argv[1], name)
        with open(path, "w") as fh:
            fh.write("sample,geometry,L*,a*,b*\\n" + "".join(edit(list(ROWS))))
        return path

    good = csv("good.csv")
    options = dict(negative="fold", clamp="shared") if sys.argv[2] == "options" else {}
    split = pipeline.fit_file_document([good], **options)
    serial, text = pipeline.fit_document(pipeline.read_paths([good]), **options)
    assert split is not None and b"".join(split[1]) == text.encode()
    assert pipeline.briefs(split[0]) == pipeline.briefs(serial) and len(split[0]) == 900
    assert split[0][-1] == serial[-1] and list(split[0]) == list(serial)
    # Again with the kernel's thread pool running here (every part is fitted tile by tile).
    assert any(t.name.startswith("gonio-fit") for t in threading.enumerate())
    assert b"".join(pipeline.fit_file_document([good], **options)[1]) == text.encode()
    if options:
        print("same")
        sys.exit()

    def bad_cell(k):
        return lambda rows: rows[:k] + [rows[k].replace(",45as", ",45az")] + rows[k + 1:]

    def too_few(rows):
        return [r for r in rows if not (r.startswith("S00800,") and "45as1" not in r)]

    nones = {
        "a name in two parts": lambda rows: rows + ["S00000,45as15,1,2,3\\n"],
        "a bad cell in the child's part": bad_cell(len(ROWS) - 5),
        "a bad cell in this process's part": bad_cell(5),
        "a sample with too few angles": too_few,
    }
    for what, edit in nones.items():
        assert pipeline.fit_file_document([csv("x.csv", edit)]) is None, what
    real_start = _fork.start
    _fork.start = lambda fn, *args, **kw: real_start(lambda *a: os._exit(3), *args, **kw)
    assert pipeline.fit_file_document([good]) is None, "a child that died"
    _fork.start = real_start
    assert pipeline.fit_file_document([good, good]) is None, "two files"
    _fork.workers = real_workers
    stop = threading.Event()
    other = threading.Thread(target=stop.wait, daemon=True)
    other.start()
    assert pipeline.fit_file_document([good]) is None, "a thread running"
    stop.set()
    print("same")
""")


@pytest.mark.parametrize("options", ["default", "options"])
def test_one_big_csv_read_and_fitted_in_parts(tmp_path, options):
    done = subprocess.run([sys.executable, "-c", SPLIT, str(tmp_path), options],
                          capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-3000:]
    assert done.stdout.strip() == "same"
