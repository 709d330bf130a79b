"""The lab pipeline: instrument exports -> fitted control-point samples, in one batch.

``fit_paths(paths)`` reads every file (:mod:`gonio_fit.readers`), prepares one
curve set per sample and illumination angle, and fits all of them with a single
batched call of :func:`gonio_fit.fit` (ragged samples padded with weight 0, which
leaves every exact least-squares fit unchanged; a big batch is split between this
process and forks of it, one per core, :func:`fit_batch`). Replicate readings are fitted
together as repeated angles and kept as replicates in the output
(``extra["replicate"]``), so the uncertainty code can estimate noise from them.

Negative aspecular angles (beyond the specular direction, e.g. ``45as-15``)
cannot be fitted by the clamped model, which starts at the specular direction.
``negative="exclude"`` (default) keeps them out of the fit and lists them in
``excluded_angles_deg`` (their readings in ``extra["excluded_lab"]``);
``negative="fold"`` fits them at |θ| (the curve is assumed symmetric about the
specular direction) and keeps the signed angles in ``extra["measured_angles_deg"]``.
"""

from __future__ import annotations

import contextlib
import dataclasses
import fnmatch
import math
import os
import sys
import threading
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path
from typing import NamedTuple

import numpy as np

from gonio_fit import _fork
from gonio_fit._gc import gc_paused
from gonio_fit._records import build
from gonio_fit.io.document import ChannelFit, Sample
from gonio_fit.io.errors import InputError
from gonio_fit.io.readers import Batch, Measurement, read_collecting

__all__ = ["EXPORT_SUFFIXES", "Brief", "FittedSamples", "briefs", "delta_e00", "expand_paths",
           "fit_batch", "fit_document", "fit_file_document", "fit_measurements", "fit_parts",
           "fit_paths", "read_paths"]

EXPORT_SUFFIXES = (".csv", ".txt", ".tsv", ".xlsx", ".cxf", ".xml")
MIN_ANGLES = 3
#: Files at which reading is spread over processes (below it a pool costs more than it saves)
PARALLEL_MIN_FILES = 16
_CHANNEL_FIELDS = tuple(f.name for f in dataclasses.fields(ChannelFit))


def _is_export(path: Path, patterns: Sequence[str] | None) -> bool:
    name = path.name
    if name.startswith((".", "~$")):  # hidden files, Excel's lock files of open workbooks
        return False
    if patterns:
        return any(fnmatch.fnmatch(name, p) for p in patterns)
    return path.suffix.lower() in EXPORT_SUFFIXES


def expand_paths(paths: Iterable[str | os.PathLike], *,
                 patterns: Sequence[str] | None = None) -> list[Path]:
    """Files as given; folders contribute their export files, recursively and sorted
    (by default every file with an export suffix; ``patterns`` such as ``*.xlsx``
    choose by name). Hidden files and folders are left out."""
    out: list[Path] = []
    for p in map(Path, paths):
        if p.is_dir():
            found = []
            for root, dirs, files in os.walk(p):
                dirs[:] = sorted(d for d in dirs if not d.startswith("."))
                found.extend(q for q in map(Path(root).joinpath, files)
                             if _is_export(q, patterns) and q.is_file())
            if not found:
                what = ", ".join(patterns) if patterns else ", ".join(EXPORT_SUFFIXES)
                raise InputError(f"folder holds no export files ({what})", file=str(p))
            out.extend(sorted(found))
        else:
            out.append(p)
    return out


def fit_paths(
    paths: Sequence[str | os.PathLike],
    *,
    format: str | None = None,
    clamp: str = "per-channel",
    negative: str = "exclude",
    keep_going: bool = False,
    on_skip: Callable[[str], None] | None = None,
    on_note: Callable[[str], None] | None = None,
    illuminant: str | None = None,
    observer: str | None = None,
    theta_max_deg: float = 180.0,
    patterns: Sequence[str] | None = None,
) -> list[Sample]:
    """Read and fit every sample of every file (folders: their export files).

    Raises :class:`InputError` (file, line, column / sheet cell) on bad input.
    With ``keep_going`` bad samples (and unreadable files) are skipped and
    reported through ``on_skip(message)``.
    """
    measurements = read_paths(paths, format=format, keep_going=keep_going, on_skip=on_skip,
                              on_note=on_note, illuminant=illuminant, observer=observer,
                              patterns=patterns)
    return fit_measurements(measurements, clamp=clamp, negative=negative, keep_going=keep_going,
                            on_skip=on_skip, theta_max_deg=theta_max_deg)


def _pool(workers: int):
    """A process pool for reading. Forked while JAX has not started a backend (cheap:
    the readers are already imported; a spawned worker would import everything again,
    seconds on a loaded machine); spawned otherwise, because forking a process that
    runs XLA's threads can deadlock. Its workers fork no more (a big CxF file in one of
    them is read whole, not in a part per core: the pool has a process per core)."""
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    method = "fork" if sys.platform == "linux" and not _fork.jax_started() else "spawn"
    return ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context(method),
                               initializer=_fork.pooled)


@gc_paused()
def read_paths(paths, *, format=None, keep_going=False, on_skip=None, on_note=None,
               illuminant=None, observer=None, patterns=None, workers: int | None = None,
               on_progress: Callable[[int, int], None] | None = None) -> list[Measurement]:
    """Read every file, in parallel processes when there are many (``workers``:
    default one per core from :data:`PARALLEL_MIN_FILES` files on, 1 = in this
    process). Messages and errors are reported in file order, as a serial read
    would; ``on_progress(done, total)`` after each file."""
    skip = on_skip or (lambda message: None)
    note = on_note or (lambda message: None)
    files = expand_paths(paths, patterns=patterns)
    if workers is None:
        workers = min(os.cpu_count() or 1, len(files)) if len(files) >= PARALLEL_MIN_FILES else 1
    args = dict(format=format, illuminant=illuminant, observer=observer, keep_going=keep_going)
    if workers <= 1:
        results: Iterable = (read_collecting(str(f), **args) for f in files)
        return _gather(results, len(files), keep_going, skip, note, on_progress)
    with _pool(workers) as pool:
        chunk = max(1, len(files) // (8 * workers))
        results = pool.map(_read_file, [(str(f), args) for f in files], chunksize=chunk)
        return _gather(results, len(files), keep_going, skip, note, on_progress)


def _read_file(job):
    file, args = job
    return read_collecting(file, **args)


def _gather(results, total, keep_going, skip, note, on_progress) -> list[Measurement]:
    measurements: list[Measurement] = []
    for done, (found, messages, error) in enumerate(results, start=1):
        for kind, message in messages:
            (skip if kind == "skip" else note)(message)
        if error is not None:
            error = InputError(error.pop("message"), **error)
            if not keep_going:
                raise error
            skip(f"skipped file: {error}")
        measurements.extend(found)
        if on_progress is not None:
            on_progress(done, total)
    return measurements


@gc_paused()
def fit_measurements(
    measurements: Sequence[Measurement],
    *,
    clamp: str = "per-channel",
    negative: str = "exclude",
    keep_going: bool = False,
    on_skip: Callable[[str], None] | None = None,
    theta_max_deg: float = 180.0,
) -> list[Sample]:
    """Fit measurements with one batched :func:`gonio_fit.fit` call."""
    return _fit(measurements, clamp=clamp, negative=negative, keep_going=keep_going,
                on_skip=on_skip, theta_max_deg=theta_max_deg, text=False)[0]


@gc_paused()
def fit_document(measurements: Sequence[Measurement], **options) -> tuple[list[Sample], str]:
    """:func:`fit_measurements` (the same options) and the samples' document text
    (:func:`gonio_fit.io.document.dumps`, the same text), each part of a big batch
    packed and written in the process that fitted it."""
    from gonio_fit.io import document

    out, lines = _fit(measurements, text=True, **options)
    return out, document.dumps(out) if lines is None else document.join_lines(lines)


@gc_paused()
def fit_file_document(paths: Sequence[str | os.PathLike], *, format: str | None = None,
                      patterns: Sequence[str] | None = None, clamp: str = "per-channel",
                      negative: str = "exclude", theta_max_deg: float = 180.0
                      ) -> tuple[Sequence[Sample], list[bytes]] | None:
    """``fit_document(read_paths(paths))`` (the same options) for one plain long CSV big
    enough (:func:`~gonio_fit.io.readers.generic.plain_long_parts`): cut between samples
    into one part per core, each part read, fitted and written by its own process, so the
    parse does not run on one core before the fork. The same samples (built on first
    access, but for their summary fields, :func:`briefs`), and the text in UTF-8, in
    pieces to write one after the other (:func:`~gonio_fit.io.document.utf8_pieces`:
    never put together in one string, nor encoded here again); None where this does
    not apply, or where any part needs the whole file (a cell to check or to place, a
    sample in two parts, a sample that does not fit), for the caller to read and fit it
    as usual, with the same results and errors as without this."""
    from gonio_fit.io import document, readers
    from gonio_fit.io.readers import generic

    try:
        files = expand_paths(paths, patterns=patterns)
        if len(files) != 1:
            return None
        data = files[0].read_bytes()
    except (InputError, OSError):
        return None
    workers = _fork.workers(len(data), 1)
    if workers < 2 or data[:4] in (b"PK\x03\x04", b"\xd0\xcf\x11\xe0") \
            or format == "cxf" or readers._looks_like_cxf(data):
        return None
    file, options = str(files[0]), generic.Options(format=format)
    # Equal parts: each process reads and fits its own at the same pace (measured).
    found = generic.plain_long_parts(data, file, options, [1.0] * workers)
    if found is None:
        return None
    parts, encoding = found
    fit_options = dict(clamp=clamp, negative=negative, theta_max_deg=theta_max_deg)

    def read_part(k: int) -> Sequence[Measurement] | None:
        """Part k's measurements, as a batch (none of them made until asked for)."""
        text, before = parts[k]
        try:
            return generic.read_plain_long(text, file, options, encoding=encoding,
                                           rows_before=before, batch=True)
        except InputError:  # the whole file's reading says where first
            return None

    def fitted(measurements: Sequence[Measurement]) -> tuple[list, list[str]] | None:
        # In calls of one tile, which the kernel runs in the calling thread: with a
        # process per core its thread pool only crowds the cores (measured, 10,000
        # samples on 2 cores: 1.19 against 1.41 s wall, 1.98 against 2.16 s CPU), and
        # a child never gives work to a copy of a pool whose threads it has not got.
        try:
            out, lines = _fit(measurements, text=True, processes=1, tiles=True,
                              **fit_options)
        except InputError:  # a sample that does not fit: the whole batch says which
            return None
        return None if lines is None else (out, lines)

    def child(tell: Callable, k: int) -> tuple[str, tuple] | None:
        """Part k's document text and its samples' briefs, by field (pickled so in a
        third of the time of the briefs themselves, measured)."""
        measurements = read_part(k)
        tell(None if measurements is None else _names(measurements))
        done = None if measurements is None else fitted(measurements)
        if done is None:
            return None
        return ",\n".join(done[1]).encode(), tuple(zip(*briefs(done[0]), strict=True))

    # The first read's and fit's imports and caches made once, here, before the fork
    # (the module of the kernel's thread pool too, which its first big batch imports).
    import concurrent.futures  # noqa: F401

    import pyarrow.csv  # noqa: F401

    _fit([_WARM], text=True, processes=1, **fit_options)
    children = []
    try:
        for k in range(1, len(parts)):
            children.append(_fork.start(child, k, tell=True))
        mine = read_part(0)
        if mine is None:
            return None
        names = set(_names(mine))
        for _, fd in children:  # every part read, and no sample name in two
            theirs = _fork.hear(fd)
            if theirs is None or not names.isdisjoint(theirs):
                return None
            names.update(theirs)
        done = fitted(mine)
        if done is None:
            return None
        samples, lines = done
        summary = briefs(samples)
        runs = [",\n".join(lines).encode()]  # each part's lines, in UTF-8
        while children:
            got = _fork.collect(*children.pop(0))
            if got is None:
                return None
            runs.append(got[0])
            summary += map(Brief._make, zip(*got[1], strict=True))
    finally:
        for pid, fd in children:
            os.close(fd)
            _fork.stop(pid)

    def build() -> list[Sample]:
        """Every sample, the other parts' read and fitted again here."""
        return [*samples, *(s for k in range(1, len(parts))
                            for s in fit_measurements(read_part(k), **fit_options))]

    return _SplitSamples(summary, build), document.utf8_pieces(runs)


def _fit(measurements, *, clamp="per-channel", negative="exclude", keep_going=False,
         on_skip=None, theta_max_deg=180.0, text: bool, processes: int | None = None,
         tiles: bool = False) -> tuple[list[Sample], list[str] | None]:
    """The samples and (``text``) their document lines, or None where one is refused
    (:func:`document.dumps` of the samples then says why); ``processes`` and ``tiles``
    as :func:`fit_parts`."""
    from gonio_fit.io import document

    if clamp not in ("per-channel", "shared"):
        raise ValueError(f"clamp must be 'per-channel' or 'shared', got {clamp!r}")
    if negative not in ("exclude", "fold"):
        raise ValueError(f"negative must be 'exclude' or 'fold', got {negative!r}")
    if not measurements:
        return [], []
    count = len(measurements)
    flat = _readings(measurements)
    lens, asp_all, lab_all = flat.lens, flat.aspecular, flat.lab
    seg = np.repeat(np.arange(count), lens)
    if negative == "fold":
        keep = np.ones(len(asp_all), bool)
        has_negative = np.zeros(count, bool)
    else:
        keep = asp_all >= 0
        has_negative = np.bincount(seg[~keep], minlength=count) > 0
    # A sample without negative angles is fitted at |θ| (so -0.0 reads as 0.0).
    ang_all = np.where(has_negative[seg], asp_all, np.abs(asp_all))[keep]
    seg_kept, lab_kept = seg[keep], lab_all[keep]
    order = np.lexsort((ang_all, seg_kept))
    s_sorted, a_sorted = seg_kept[order], ang_all[order]
    new_value = np.ones(len(order), bool)
    new_value[1:] = (s_sorted[1:] != s_sorted[:-1]) | (a_sorted[1:] != a_sorted[:-1])
    distinct = np.bincount(s_sorted[new_value], minlength=count)
    good = distinct >= MIN_ANGLES
    for i in np.flatnonzero(~good).tolist():
        m = measurements[i]
        used = m.aspecular_deg >= 0 if has_negative[i] else None
        angles = np.abs(m.aspecular_deg) if used is None else m.aspecular_deg[used]
        values = sorted(set(angles.tolist()))
        left_out = " after leaving out negative aspecular angles" if used is not None else ""
        ill = "" if m.illumination_deg is None else f" at {m.illumination_deg:g}° illumination"
        err = m.error(
            f"sample {m.name!r}{ill} has {len(values)} usable distinct angle(s)"
            f"{left_out} ({', '.join(f'{a:g}' for a in values) or 'none'}); the clamped "
            f"quadratic needs at least {MIN_ANGLES}"
            + (" (try --negative fold)" if used is not None else ""))
        if not keep_going:
            raise err
        if on_skip is not None:
            on_skip(f"skipped sample {m.name!r}: {err}")
    fitted_idx = np.flatnonzero(good)
    if not len(fitted_idx):
        return [], []

    # Pack the fitted samples, ragged ones padded with weight 0 (at their first reading).
    row_of = np.full(count, -1)
    row_of[fitted_idx] = np.arange(len(fitted_idx))
    in_fit = good[seg_kept]
    rows = row_of[seg_kept[in_fit]]
    n_kept = np.bincount(seg_kept, minlength=count)
    starts = np.concatenate([[0], np.cumsum(n_kept)[:-1]])
    pos = np.arange(len(seg_kept))[in_fit] - starts[seg_kept[in_fit]]
    n_max = int(n_kept[fitted_idx].max())
    S = len(fitted_idx)
    first = starts[fitted_idx]
    theta = np.repeat(ang_all[first][:, None], n_max, axis=1)
    lab = np.repeat(lab_kept[first][:, None, :], n_max, axis=1)
    weight = np.zeros((S, n_max))
    theta[rows, pos] = ang_all[in_fit]
    lab[rows, pos] = lab_kept[in_fit]
    weight[rows, pos] = 1.0
    lab_t = np.moveaxis(lab, 1, 2)  # (S, 3, n)
    w3 = np.broadcast_to(weight[:, None, :], lab_t.shape)
    angles = theta if clamp == "shared" else theta[:, None, :]
    n_kept_l, has_negative_l = n_kept.tolist(), has_negative.tolist()
    replicates, stamps, where = flat.replicate, flat.timestamps, flat.source_rows
    bounds = np.concatenate([[0], np.cumsum(lens)]).tolist()
    folded = (np.minimum.reduceat(asp_all, bounds[:-1]) < 0).tolist() if negative == "fold" \
        else None
    fitted_l = fitted_idx.tolist()
    # Whether the strings of the fit's records are plain ASCII that neither orjson nor
    # json escapes (their two texts of such a record are then the same).
    try:
        probe = "".join([*filter(None, stamps), *where]) if text else "\\"
    except TypeError:
        probe = "\\"
    plain_text = probe.isascii() and probe.isprintable() and '"' not in probe \
        and "\\" not in probe

    def fitted_fields(result: dict[str, np.ndarray], lo: int, hi: int) -> tuple:
        """What samples lo:hi are made of, from their fits, as lists: each channel's 7
        numbers and status, the Lab rows and angles, each sample's fit RMS (None: not
        finite) and whether its angles and Lab are all finite."""
        from gonio_fit.model import evaluate

        th, lb, wt = theta[lo:hi], lab[lo:hi], weight[lo:hi]
        # The fitted curves at the fitted angles, all of the part's samples in one call.
        fitted = np.asarray(evaluate(th[:, :, None], result["face"][:, None, :],
                                     result["flop"][:, None, :],
                                     result["theta_c_deg"][:, None, :]))
        de = delta_e00(lb, fitted)
        rms = np.sqrt(np.sum(de**2 * wt, axis=1) / np.sum(wt, axis=1))
        finite = np.isfinite(rms)
        for k in _CHANNEL_FIELDS[:-1]:
            finite &= np.all(np.isfinite(result[k]), axis=-1)
        data_finite = np.all(np.isfinite(lb), axis=(1, 2)) & np.all(np.isfinite(th), axis=1)
        # Per sample only what is its own: every list below is made in one pass.
        numbers = np.stack([result[k] for k in _CHANNEL_FIELDS[:-1]], axis=-1).reshape(-1, 7)
        rms_l = [r if f else None for r, f in zip(rms.tolist(), finite.tolist(), strict=True)]
        return (numbers.tolist(), result["status"].ravel().tolist(),
                list(map(tuple, lb.reshape(-1, 3).tolist())), th.tolist(), rms_l,
                data_finite.tolist())

    def extra_of(i: int) -> tuple[dict, tuple]:
        """The fit's record of sample i (its ``extra``) and its excluded angles (its
        measurement made only where the record holds more than the flat readings)."""
        a, b = bounds[i], bounds[i + 1]
        used = None
        if has_negative_l[i]:
            m = measurements[i]
            used = keep[a:b]
            extra = _extra_with_excluded(m, used, negative)
            excluded = tuple(m.aspecular_deg[~used].tolist())
        else:
            extra = {"kind": "measured", "replicate": replicates[a:b],
                     "timestamps": stamps[a:b], "source_rows": where[a:b],
                     "negative": negative}
            excluded = ()
            if folded is not None and folded[i]:
                extra["measured_angles_deg"] = measurements[i].aspecular_deg.tolist()
        if flat.adds_metadata[i]:
            _add_metadata(extra, measurements[i], used)
        return extra, excluded

    def samples_of(result: dict[str, np.ndarray], lo: int, hi: int) -> list[Sample | None]:
        """Samples lo:hi from their fits (None: not finite)."""
        numbers, statuses, lab_rows, theta_l, rms_l, _ = fitted_fields(result, lo, hi)
        fits = [build(ChannelFit, zip(_CHANNEL_FIELDS, (*v, status), strict=True))
                for v, status in zip(numbers, statuses, strict=True)]
        out: list[Sample | None] = []
        for s_, i in enumerate(fitted_l[lo:hi]):
            if rms_l[s_] is None:
                out.append(None)
                continue
            m = measurements[i]
            extra, excluded = extra_of(i)
            k, j, r = n_kept_l[i], 3 * s_, n_max * s_
            out.append(build(Sample, {
                "name": m.name, "source": m.source, "illumination_deg": m.illumination_deg,
                "illuminant": m.illuminant, "observer": m.observer,
                "angles_deg": tuple(theta_l[s_][:k]), "lab": tuple(lab_rows[r:r + k]),
                "excluded_angles_deg": excluded, "clamp": clamp,
                "channels": {"L": fits[j], "a": fits[j + 1], "b": fits[j + 2]},
                "fit_rms_delta_e00": rms_l[s_], "extra": extra}))
        return out

    def lines_of(result: dict[str, np.ndarray], lo: int, hi: int) -> tuple[list, list]:
        """Each of samples lo:hi's fit RMS (None: not finite) and document line (None:
        not finite, or one that :func:`document.dumps` refuses), the text that
        :func:`document.sample_line` writes of :func:`samples_of`'s samples, without
        building them where it is provably the same: a sample with the fit's plain
        record (no excluded or folded angles, no metadata) of plain strings, and
        finite numbers, is one orjson object (the record's text, orjson's, is then the
        json text that sample_line writes); any other, from its sample."""
        import orjson

        numbers, statuses, lab_rows, theta_l, rms_l, data_finite = fitted_fields(
            result, lo, hi)
        # Each channel's fit as orjson writes a ChannelFit (its fields in their order:
        # _CHANNEL_FIELDS); a literal, 2.4x dict(zip(...)) for 15,000 (measured).
        fits = [{"face": face, "flop": flop, "theta_c_deg": theta_c, "A": A, "B": B, "C": C,
                 "rss": rss, "status": status}
                for (face, flop, theta_c, A, B, C, rss), status in zip(
                    numbers, statuses, strict=True)]
        lines: list[str | None] = []
        built = None  # the part's samples, made for the first sample that needs its own
        for s_, i in enumerate(fitted_l[lo:hi]):
            rms = rms_l[s_]
            if rms is None:
                lines.append(None)
                continue
            line = None
            if plain_text and data_finite[s_] and not has_negative_l[i]:
                extra, _ = extra_of(i)
                ill = flat.illumination[i]
                if len(extra) == 5 and (ill is None or math.isfinite(ill)):
                    k, j, row = n_kept_l[i], 3 * s_, n_max * s_
                    extra.update(
                        name=flat.names[i], source=flat.sources[i], illumination_deg=ill,
                        illuminant=flat.illuminants[i], observer=flat.observers[i],
                        angles_deg=theta_l[s_][:k], lab=lab_rows[row:row + k],
                        excluded_angles_deg=(), clamp=clamp,
                        channels={"L": fits[j], "a": fits[j + 1], "b": fits[j + 2]},
                        fit_rms_delta_e00=rms)
                    with contextlib.suppress(TypeError):  # a value orjson does not take
                        line = orjson.dumps(extra).decode()
            if line is None:
                built = built or samples_of(result, lo, hi)
                line = _lines(document, [built[s_]])[0]
            lines.append(line)
        return rms_l, lines

    def pack(result: dict[str, np.ndarray], lo: int, hi: int) -> tuple[list, None]:
        """Samples lo:hi (None: not finite)."""
        return samples_of(result, lo, hi), None

    def pack_lines(result: dict[str, np.ndarray], lo: int, hi: int) -> tuple:
        """Samples lo:hi's document lines (joined where every one is written) and what
        the samples are made of (their fits), with the few fields a summary shows; not
        the samples, which are built only where something reads them (and from a forked
        child, whose pickled 5,000 samples would wait on the parent's critical path)."""
        rms, lines = lines_of(result, lo, hi)
        if lines and None not in lines:  # one string: 5,000 unpickled one by one cost more
            lines = ",\n".join(lines)
        return _Away(result, lo, hi, rms, result["status"].tolist()), lines

    parts = fit_parts(angles, lab_t, w3, clamp, theta_max_deg, pack_lines if text else pack,
                      processes=processes, tiles=tiles)
    out, kept, chunks = [], [], []  # the samples, their indices, their document text
    at = 0  # the first sample of the part
    for pid, (part, part_lines) in enumerate(parts):
        if isinstance(part, _Away):  # its samples built only when asked for
            found = [None if rms is None else _Pending(pid, k, rms, status)
                     for k, (rms, status) in enumerate(zip(part.rms, part.status, strict=True))]
            if isinstance(part_lines, str):  # every sample fitted and written
                out += found
                kept += fitted_l[at:at + len(found)]
                chunks.append(part_lines)
                at += len(found)
                continue
            part = found
        for i, sample, line in zip(fitted_l[at:at + len(part)], part,
                                   part_lines if text else part, strict=True):
            if sample is None:
                m = measurements[i]
                err = m.error(f"sample {m.name!r}: the fit overflows (values too large to fit "
                              "in float64); check the file's numbers")
                if not keep_going:
                    raise err
                if on_skip is not None:
                    on_skip(f"skipped sample {m.name!r}: {err}")
                continue
            out.append(sample)
            kept.append(i)
            chunks.append(line)
        at += len(part)
    if not text:
        return out, None
    away = {pid: part for pid, (part, _) in enumerate(parts) if isinstance(part, _Away)}
    if away:
        sources = [(flat.names[i], flat.illumination[i], flat.sources[i]) for i in kept]
        out = FittedSamples(out, sources, away, samples_of)
    return out, None if any(chunk is None for chunk in chunks) else chunks


class _Readings(NamedTuple):
    """Every reading of a batch of samples, sample after sample, in flat arrays and
    lists (timestamps: None where the file has none), and each sample's own fields."""

    lens: np.ndarray
    aspecular: np.ndarray
    lab: np.ndarray
    replicate: list
    timestamps: list
    source_rows: list
    names: list
    illumination: list
    sources: list
    illuminants: list
    observers: list
    adds_metadata: list  # whether _add_metadata adds to the sample's record


def _names(measurements: Sequence[Measurement]) -> list[str]:
    return measurements.names if isinstance(measurements, Batch) else [
        m.name for m in measurements]


def _readings(measurements: Sequence[Measurement]) -> _Readings:
    """The readings of measurements (one numpy pass, not one per sample), from a
    :class:`~gonio_fit.io.readers.Batch` without making its measurements."""
    if isinstance(measurements, Batch):
        b, n = measurements, len(measurements)
        first = b[0]  # what every sample of a batch shares
        return _Readings(
            np.diff(b.bounds), b.aspecular.astype(float), b.lab.reshape(-1, 3).astype(float),
            b.replicate.tolist(), [t or None for t in b.timestamps], list(b.source_rows),
            b.names, b.illumination, [first.source] * n, [first.illuminant] * n,
            [first.observer] * n, [_adds_metadata(first)] * n)
    ms = measurements
    return _Readings(
        np.fromiter((len(m.aspecular_deg) for m in ms), np.int64, count=len(ms)),
        np.concatenate([m.aspecular_deg for m in ms]).astype(float),
        np.concatenate([m.lab for m in ms]).reshape(-1, 3).astype(float),
        np.concatenate([m.replicate for m in ms]).tolist(),
        [t or None for m in ms for t in m.timestamps],
        [row for m in ms for row in m.source_rows],
        [m.name for m in ms], [m.illumination_deg for m in ms], [m.source for m in ms],
        [m.illuminant for m in ms], [m.observer for m in ms], list(map(_adds_metadata, ms)))


class Brief(NamedTuple):
    """What a summary of a fitted sample shows (without the sample itself)."""

    name: str
    illumination_deg: float | None
    source: str
    statuses: tuple[str, str, str]
    fit_rms_delta_e00: float


def briefs(samples: Sequence[Sample]) -> list[Brief]:
    """The summary fields of samples (those of a :class:`FittedSamples` without building
    its samples)."""
    if isinstance(samples, FittedSamples | _SplitSamples):
        return samples.briefs()
    return [_brief(s) for s in samples]


def _brief(s: Sample) -> Brief:
    ch = s.channels
    return Brief(s.name, s.illumination_deg, s.source,
                 (ch["L"].status, ch["a"].status, ch["b"].status), s.fit_rms_delta_e00)


class _Away(NamedTuple):
    """A part of :func:`fit_document` (this process's or a forked child's): its fits
    (samples lo:hi of the batch), each sample's fit RMS (None: not finite) and channel
    statuses."""

    result: dict
    lo: int
    hi: int
    rms: list
    status: list


class _Pending(NamedTuple):
    """A sample of a child's part, not built yet: the part, its place there, its fit
    RMS and statuses."""

    part: int
    k: int
    rms: float
    status: list


class FittedSamples(Sequence):
    """The samples of :func:`fit_document`, each part's built in this process on first
    access (from its fits, a forked child's too: the same samples, bit for bit, as
    :func:`fit_measurements`); :meth:`briefs` builds none."""

    def __init__(self, items: list, sources: list[tuple], away: dict, build: Callable):
        """``sources``: each item's name, illumination angle and source."""
        self._items, self._sources, self._away, self._build = items, sources, away, build

    def __len__(self) -> int:
        return len(self._items)

    def __getitem__(self, index):
        if isinstance(index, slice):
            return [self[i] for i in range(*index.indices(len(self)))]
        item = self._items[index]
        if isinstance(item, _Pending):
            self._materialize(item.part)
            item = self._items[index]
        return item

    def __iter__(self):
        return (self[i] for i in range(len(self)))

    def _materialize(self, pid: int) -> None:
        part = self._away.pop(pid)
        built = self._build(part.result, part.lo, part.hi)
        self._items = [built[it.k] if isinstance(it, _Pending) and it.part == pid else it
                       for it in self._items]

    def briefs(self) -> list[Brief]:
        out = []
        for item, (name, illumination, source) in zip(self._items, self._sources, strict=True):
            if isinstance(item, _Pending):
                out.append(Brief(name, illumination, source, tuple(item.status), item.rms))
            else:
                out.append(_brief(item))
        return out


#: A measurement to fit first (:func:`fit_file_document`)
_WARM = Measurement(
    name="warm-up", source="", illumination_deg=45.0, illuminant="D65", observer="10",
    aspecular_deg=np.array([15.0, 45.0, 110.0]),
    lab=np.array([[90.0, 1.0, 2.0], [60.0, 1.0, 2.0], [40.0, 1.0, 2.0]]),
    replicate=np.ones(3, np.int64), timestamps=("", "", ""), source_rows=("", "", ""))


class _SplitSamples(Sequence):
    """The samples of :func:`fit_file_document`: their summary fields, and the samples
    built on first access."""

    def __init__(self, briefs: list[Brief], build: Callable[[], list[Sample]]):
        self._briefs, self._build, self._items = briefs, build, None

    def __len__(self) -> int:
        return len(self._briefs)

    def __getitem__(self, index):
        if self._items is None:
            self._items = self._build()
        return self._items[index]

    def briefs(self) -> list[Brief]:
        return list(self._briefs)


def _lines(document, samples: list) -> list[str | None]:
    """The document lines of samples (None for a sample that is None or that the
    document refuses: a non-finite number)."""
    out: list[str | None] = []
    for s in samples:
        try:
            out.append(None if s is None else document.sample_line(s))
        except ValueError:
            out.append(None)
    return out
#: Samples per process from which a batch is fitted in several processes (this one and
#: forks of it, one per core): below it a fork costs more than it saves (measured)
FORK_MIN_SAMPLES = 1024
#: This process's part of a batch fitted in several (:func:`fit_parts`), against a
#: child's 1 (measured on 2 cores: 10,000 samples, 0.5 and 0.6 of them here both later)
HERE_WEIGHT = 1.2


def fit_batch(angles: np.ndarray, values: np.ndarray, weights: np.ndarray, clamp: str,
              theta_max_deg: float) -> dict[str, np.ndarray]:
    """:func:`gonio_fit.fit` over a batch of samples (first axis): its fields face ...
    status, each (S, 3) (the parts of :func:`fit_parts` put together)."""
    out = fit_parts(angles, values, weights, clamp, theta_max_deg)
    return {k: np.concatenate([o[k] for o in out]) for k in _CHANNEL_FIELDS}


def fit_parts(angles: np.ndarray, values: np.ndarray, weights: np.ndarray, clamp: str,
              theta_max_deg: float, then: Callable | None = None,
              away: Callable | None = None, processes: int | None = None,
              tiles: bool = False) -> list:
    """:func:`gonio_fit.fit` over a batch of samples (first axis), in parts: for each
    part ``then(fields, lo, hi)`` of its samples lo:hi (default: the fields face ...
    status, each (hi - lo, 3)), in the order of the samples; ``away`` (default ``then``)
    instead in a forked child (a failed child's part is redone here with ``then``), in at
    most ``processes`` (``tiles``: in calls of one numpy tile, for a forked child of a
    process whose kernel's thread pool runs).

    A big batch on the kernel's numpy path is split into one part per core, fitted (and
    passed to ``then``) by this process and forks of it: numpy runs one core per process
    (the kernel's threads share one interpreter lock), and so does the Python that
    packs the results. The kernel fits every curve on its own, so the parts are the same
    numbers, bit for bit, as one call (tested)."""
    from gonio_fit.fit import _NUMPY_TILE, NUMPY_MAX_CURVES, fit

    then = then or (lambda fields, lo, hi: fields)

    def fields(results) -> dict[str, np.ndarray]:
        return {k: np.concatenate([np.asarray(getattr(r, k)) for r in results])
                for k in _CHANNEL_FIELDS}

    count = len(values)
    workers = _fork.workers(count, FORK_MIN_SAMPLES) if 3 * count <= NUMPY_MAX_CURVES else 1
    workers = min(workers, processes or workers)

    def part(lo: int, hi: int, step: int, then=then):
        calls = [slice(i, min(i + step, hi)) for i in range(lo, hi, step)]
        return then(fields([fit(angles[c], values[c], weights=weights[c], clamp=clamp,
                                theta_max_deg=theta_max_deg) for c in calls]), lo, hi)

    # Where the kernel's thread pool already runs here, a child fits at most one numpy
    # tile per call: fit() then runs in the calling thread and never gives work to the
    # pool's copy, whose threads do not exist in the child. (Else each process fits its
    # part in one call: 20 % less CPU than calls of one tile, measured.)
    tile = max(1, _NUMPY_TILE // 3)
    if workers == 1:
        return [part(0, count, tile if tiles else count)]
    step = tile if threading.active_count() > 1 else count
    # This process's part a little bigger than a child's: its kernel's thread pool takes
    # the second core from the child for a while (measured: the two then end together).
    here = round(count * HERE_WEIGHT / (workers - 1 + HERE_WEIGHT))
    bounds = [0] + [here + (count - here) * k // (workers - 1) for k in range(workers)]
    parts = list(zip(bounds[:-1], bounds[1:], strict=True))
    # The first call's lazy imports and caches made once, here, before the fork, not
    # again in every process (numpy 2.4's np.unique imported numpy.ma: 60-75 ms each).
    then(fields([fit(angles[:1], values[:1], weights=weights[:1], clamp=clamp,
                     theta_max_deg=theta_max_deg)]), 0, 1)
    return _fork.run_parts(lambda lo, hi: part(lo, hi, step, away or then), parts,
                           here=lambda lo, hi: part(lo, hi, hi - lo))  # its own pool works


def _extra_with_excluded(m: Measurement, used: np.ndarray, negative: str) -> dict:
    """The fit's record of a sample with readings left out (``used`` False)."""
    idx = np.flatnonzero(used).tolist()
    out_idx = np.flatnonzero(~used).tolist()
    return {
        "kind": "measured",
        "replicate": m.replicate[used].tolist(),
        "timestamps": [m.timestamps[i] or None for i in idx],
        "source_rows": [m.source_rows[i] for i in idx],
        "negative": negative,
        "excluded_lab": m.lab[~used].tolist(),
        "excluded_replicate": m.replicate[~used].tolist(),
        "excluded_source_rows": [m.source_rows[i] for i in out_idx],
    }


def _adds_metadata(m: Measurement) -> bool:
    """Whether :func:`_add_metadata` adds anything to the sample's record."""
    return bool("qc_job" in m.metadata or "standard" in m.metadata or m.texture
                or m.columns or m.spectral_delta_e00 is not None)


def _add_metadata(extra: dict, m: Measurement, used: np.ndarray | None) -> None:
    """The file's metadata, texture, extra columns and spectral check of a sample (only
    its fitted readings; ``used`` None: all)."""
    for key in ("qc_job", "standard"):
        if key in m.metadata:
            extra[key] = m.metadata[key]
    if m.texture:
        extra["texture"] = {g: dict(v) for g, v in m.texture.items()}
    if m.columns:
        keep = range(len(m.source_rows)) if used is None else np.flatnonzero(used).tolist()
        extra["columns"] = {h: [vals[i] for i in keep] for h, vals in m.columns.items()}
    if m.spectral_delta_e00 is not None:
        de = m.spectral_delta_e00
        have = np.isfinite(de)
        extra["spectral_check"] = {
            "conditions": m.metadata.get("spectral_conditions", ""),
            "method": "ASTM E308 (colour.sd_to_XYZ)",
            "readings": int(have.sum()),
            "delta_e00_mean": float(de[have].mean()) if have.any() else None,
            "delta_e00_max": float(de[have].max()) if have.any() else None,
        }


def delta_e00(lab1: np.ndarray, lab2: np.ndarray) -> np.ndarray:
    """CIEDE2000 (CIE 142-2001), kL = kC = kH = 1, over (..., 3): the project's one
    colour path (:func:`gonio_fit.colorimetry.delta_e00`)."""
    from gonio_fit import colorimetry

    return colorimetry.delta_e00(lab1, lab2)
