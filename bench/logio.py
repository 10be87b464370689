"""Run-log files: write and read a :class:`bench.runlog.RunLog` as CSV or ASAM MDF4.

``write_log(log, path, fmt)`` is what ``hhb simulate`` calls; ``read_log(path)`` is what ``hhb
replay`` and ``hhb log info`` call. The format follows the suffix on reading (``.csv``, ``.mf4``).

Both formats are lossless for float64 (every value round-trips bit for bit, NaN and inf included)
and carry the sampling period, every channel's group, unit and kind, the value names of
enumerations (the mode) and the free-form metadata.

CSV layout (format 1). Comment lines start with ``#`` so that any CSV reader told to skip them
sees a plain table::

    #hhb-runlog,1
    #dt_s,0.01
    #meta,"{""cycle"": ""manhattan""}"
    #value_names,diag.mode,"{""0"": ""STANDBY"", ""1"": ""HYDROSTATIC""}"
    #unit,,1,m/s,...          one field per column below
    #kind,int,float,bool,...  one field per column below
    tick,sensor.accel_pedal,sensor.vehicle_speed_mps,...
    0,0.0,0.0,...

Floats are written with ``repr`` (the shortest text that reads back to the same double), integers
and booleans as integers.

MDF4 layout: one channel group per run-log group (acquisition name ``sensor``, ``command``,
``diag``, ``truth``, ``driver``), each with its own time master in seconds (``tick * dt_s``).
Channels keep their short names and units; floats are float64, integers int64, booleans uint8.
Enumerations (the mode) are int64 channels with a value-to-text conversion, so MDF viewers show
the mode names. The channel comment holds ``kind=...``; the header comment holds the period and
the metadata as JSON. ``asammdf`` is an optional extra (``pip install .[mdf]``) imported only
when an MDF4 file is written or read.

Writes are atomic: the file is written next to its destination under a temporary name, flushed
to disk, and renamed over the destination, so an interrupted write leaves no half-written log.
Reading never opens a file for writing.
"""

from __future__ import annotations

import contextlib
import csv
import json
import math
import os
import secrets
import warnings
import xml.etree.ElementTree as ET
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import IO, Any, Literal, cast, get_args

import numpy as np

from bench.runlog import Channel, Group, Kind, RunLog

Format = Literal["csv", "mf4"]
FORMAT_VERSION = 1
CSV_MAGIC = "#hhb-runlog"
GROUPS: tuple[str, ...] = get_args(Group)
KINDS: tuple[str, ...] = get_args(Kind)
SUFFIX_FORMAT: dict[str, Format] = {".csv": "csv", ".mf4": "mf4", ".mdf": "mf4"}
MDF_INSTALL_HINT = (
    "MDF4 logs need the optional extra 'mdf' (asammdf): pip install '.[mdf]' "
    "(or pip install asammdf), or use --format csv"
)


class LogFormatError(ValueError):
    """A log file that cannot be read as a run log; the message names the file and the place."""


class NotRunLogError(LogFormatError):
    """A readable CSV or MDF4 file that is not an hhb run log (a log from elsewhere)."""


class MdfUnavailableError(RuntimeError):
    """asammdf is not installed; the message says how to install it."""


def format_for(path: Path) -> Format:
    """The log format implied by ``path``'s suffix; refuses unknown suffixes."""
    fmt = SUFFIX_FORMAT.get(path.suffix.lower())
    if fmt is None:
        raise LogFormatError(
            f"{path}: unknown log suffix {path.suffix!r}; expected one of "
            f"{', '.join(sorted(SUFFIX_FORMAT))}"
        )
    return fmt


def import_asammdf() -> Any:
    """Import asammdf on first use, or say how to install it."""
    try:
        import asammdf
    except ImportError as exc:  # pragma: no cover - exercised by monkeypatching in tests
        raise MdfUnavailableError(MDF_INSTALL_HINT) from exc
    return asammdf


# --------------------------------------------------------------------------------------------
# Writing
# --------------------------------------------------------------------------------------------


def write_log(log: RunLog, path: Path, fmt: Format) -> None:
    """Write ``log`` to ``path`` as ``fmt`` (``"csv"`` or ``"mf4"``), atomically.

    The destination appears complete or not at all; a failure removes the temporary file.
    """
    path = Path(path)
    _check_writable(log, path)
    if fmt == "csv":
        with atomic_path(path) as tmp, open(tmp, "w", encoding="utf-8", newline="") as f:
            _write_csv(log, f)
            f.flush()
            os.fsync(f.fileno())
    elif fmt == "mf4":
        asammdf = import_asammdf()
        with atomic_path(path) as tmp:
            _write_mf4(asammdf, log, tmp)
    else:
        raise ValueError(f"{path}: unknown log format {fmt!r}; expected 'csv' or 'mf4'")


@contextlib.contextmanager
def atomic_path(path: Path) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; rename it over ``path`` on success."""
    path.parent.mkdir(parents=True, exist_ok=True)
    # The temporary name keeps the suffix (asammdf would otherwise change it on save). Created
    # with open(..., "x") rather than mkstemp so that the file gets the umask's permissions.
    while True:
        tmp = path.parent / f".{path.name}.tmp-{secrets.token_hex(6)}{path.suffix}"
        try:
            with open(tmp, "x"):
                break
        except FileExistsError:  # pragma: no cover - 48 random bits
            continue
    try:
        yield tmp
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()
        raise
    # Make the rename itself durable where the platform allows it.
    with contextlib.suppress(OSError):
        dir_fd = os.open(path.parent, os.O_RDONLY)
        try:
            os.fsync(dir_fd)
        finally:
            os.close(dir_fd)


def _check_writable(log: RunLog, path: Path) -> None:
    if not (isinstance(log.dt_s, float | int) and math.isfinite(log.dt_s) and log.dt_s > 0):
        raise ValueError(f"{path}: run log dt_s must be a finite positive number, got {log.dt_s!r}")
    n = log.tick.shape[0]
    for qname, ch in log.channels.items():
        if qname != ch.qualified_name:
            raise ValueError(f"{path}: channel key {qname!r} differs from {ch.qualified_name!r}")
        if ch.group not in GROUPS:
            raise ValueError(f"{path}: channel {qname}: group {ch.group!r} not in {GROUPS}")
        if ch.kind not in KINDS:
            raise ValueError(f"{path}: channel {qname}: kind {ch.kind!r} not in {KINDS}")
        if ch.values.shape != (n,):
            raise ValueError(
                f"{path}: channel {qname} has shape {ch.values.shape}, expected ({n},)"
            )
        if "," in ch.name or "\n" in ch.name:
            raise ValueError(f"{path}: channel name {ch.name!r} contains ',' or a newline")
        if ch.kind != "float":
            values = np.asarray(ch.values, dtype=np.float64)
            if not np.all(np.isfinite(values)) or not np.array_equal(values, np.rint(values)):
                raise ValueError(
                    f"{path}: channel {qname} is declared {ch.kind} but holds non-integer values"
                )


# Rows formatted and written per block: the text of a whole log would take about ten times the
# memory of its arrays (about 1 GB for Manhattan with its baseline); a block keeps it to a few MB.
_CSV_BLOCK_ROWS = 4096


def _csv_texts(kind: str, values: np.ndarray) -> list[str]:
    """The text of one column (or a block of it): repr for floats, decimal integers otherwise."""
    if kind != "float":
        return list(map(str, np.asarray(values).astype(np.int64).tolist()))
    values = np.ascontiguousarray(values, dtype=np.float64)
    # repr dominates the cost of writing; many channels hold few distinct values (commands,
    # flags, held signals), so format each distinct bit pattern once (bit patterns, not values:
    # -0.0 and NaN payloads stay as they are).
    bits, index = np.unique(values.view(np.uint64), return_inverse=True)
    if 4 * bits.size > values.size:
        return list(map(repr, values.tolist()))
    texts = list(map(repr, bits.view(np.float64).tolist()))
    return [texts[i] for i in index.tolist()]


def _write_csv(log: RunLog, f: IO[str], compiled: bool = True) -> None:
    """The CSV text of ``log``. Rows go out per block; ``compiled`` formats a block in one
    compiled call (:mod:`bench.csvtext`, the same bytes: ``repr`` of each float, decimal
    integers), else with ``repr`` and ``str`` column by column (the reference)."""
    channels = list(log.channels.values())
    w = csv.writer(f, lineterminator="\n")
    f.write(f"{CSV_MAGIC},{FORMAT_VERSION}\n")
    w.writerow(["#dt_s", repr(float(log.dt_s))])
    w.writerow(["#meta", json.dumps(log.meta, sort_keys=True)])
    for ch in channels:
        if ch.value_names is not None:
            names = {str(int(k)): v for k, v in sorted(ch.value_names.items())}
            w.writerow(["#value_names", ch.qualified_name, json.dumps(names)])
    w.writerow(["#unit", "", *(ch.unit for ch in channels)])
    w.writerow(["#kind", "int", *(ch.kind for ch in channels)])
    w.writerow(["tick", *(ch.qualified_name for ch in channels)])
    ticks = np.asarray(log.tick)
    values = [np.asarray(ch.values) for ch in channels]
    if compiled:
        from bench import csvtext

        is_float = [False, *(ch.kind == "float" for ch in channels)]
        # A file's bytes go straight to its buffer (ASCII, no newline translation: the file
        # is opened with newline=""); an in-memory text stream gets text.
        raw = getattr(f, "buffer", None)
        if raw is not None:
            f.flush()
    for start in range(0, ticks.shape[0], _CSV_BLOCK_ROWS):
        stop = start + _CSV_BLOCK_ROWS
        if compiled:
            block = [
                np.asarray(ticks[start:stop]).astype(np.int64),
                *(
                    np.ascontiguousarray(v[start:stop], dtype=np.float64)
                    if ch.kind == "float"
                    else np.asarray(v[start:stop]).astype(np.int64)
                    for ch, v in zip(channels, values, strict=True)
                ),
            ]
            if raw is not None:
                raw.write(csvtext.format_block_bytes(block, is_float))
            else:
                f.write(csvtext.format_block(block, is_float))
            continue
        columns = [
            _csv_texts("int", ticks[start:stop]),
            *(_csv_texts(ch.kind, v[start:stop]) for ch, v in zip(channels, values, strict=True)),
        ]
        # Fields never need quoting (numbers only).
        f.write("\n".join(map(",".join, zip(*columns, strict=True))))
        f.write("\n")


def _mdf_conversion(value_names: dict[int, str]) -> dict[str, object]:
    conv: dict[str, object] = {}
    for i, (value, name) in enumerate(sorted(value_names.items())):
        conv[f"val_{i}"] = int(value)
        conv[f"text_{i}"] = name.encode("utf-8")
    conv["default"] = b""
    return conv


def _write_mf4(asammdf: Any, log: RunLog, path: Path) -> None:
    time_s = np.asarray(log.tick, dtype=np.float64) * float(log.dt_s)
    mdf = asammdf.MDF(version="4.10")
    try:
        header = {
            "hhb_runlog": FORMAT_VERSION,
            "dt_s": repr(float(log.dt_s)),
            "tick0": int(log.tick[0]) if log.tick.size else 0,
            "meta": log.meta,
        }
        mdf.header.comment = json.dumps(header, sort_keys=True)
        for group in GROUPS:
            members = [ch for ch in log.channels.values() if ch.group == group]
            if not members:
                continue
            signals = []
            for ch in members:
                if ch.kind == "float":
                    samples = np.ascontiguousarray(ch.values, dtype=np.float64)
                elif ch.kind == "int":
                    samples = np.asarray(ch.values).astype(np.int64)
                else:
                    samples = np.asarray(ch.values).astype(np.uint8)
                conversion = _mdf_conversion(ch.value_names) if ch.value_names else None
                signals.append(
                    asammdf.Signal(
                        samples,
                        time_s,
                        name=ch.name,
                        unit=ch.unit,
                        conversion=conversion,
                        comment=f"kind={ch.kind}",
                    )
                )
            # The tick axis itself, so that time is recovered exactly rather than from seconds.
            signals.append(
                asammdf.Signal(
                    np.asarray(log.tick).astype(np.int64),
                    time_s,
                    name="tick",
                    unit="",
                    comment="kind=int; hhb tick index (time_s = tick * dt_s)",
                )
            )
            mdf.append(signals, acq_name=group, comment=f"hhb {group} channels")
        mdf.save(path, overwrite=True)
    finally:
        mdf.close()


# --------------------------------------------------------------------------------------------
# Reading
# --------------------------------------------------------------------------------------------


def read_log(path: Path, groups: Iterable[str] | None = None) -> RunLog:
    """Read an hhb run log (``.csv`` or ``.mf4``) written by :func:`write_log`.

    The file is opened read-only. Malformed files raise :class:`LogFormatError` naming the file
    and the row, column or channel at fault. Timestamps are read as they are (backwards or
    duplicated ticks are for :mod:`bench.replay.input` to judge), but ticks must be integers.
    ``groups`` limits the channels read (e.g. ``("sensor", "command", "diag")`` for a replay).
    """
    wanted = frozenset(GROUPS if groups is None else groups)
    unknown = sorted(wanted - set(GROUPS))
    if unknown:
        raise ValueError(f"read_log: unknown groups {unknown}; groups are {list(GROUPS)}")
    path = Path(path)
    fmt = format_for(path)
    if not path.is_file():
        raise LogFormatError(f"{path}: no such log file")
    if fmt == "csv":
        return _read_csv(path, wanted)
    return _read_mf4(path, wanted)


def _parse_value_names(path: Path, text: str, where: str) -> dict[int, str]:
    try:
        raw = json.loads(text)
        if not isinstance(raw, dict):
            raise TypeError("not a mapping")
        return {int(k): str(v) for k, v in raw.items()}
    except (ValueError, TypeError) as exc:
        raise LogFormatError(
            f"{path}: {where}: value names are not a JSON mapping ({exc})"
        ) from exc


def _read_csv(path: Path, groups: frozenset[str]) -> RunLog:
    with open(path, encoding="utf-8", newline="") as f:
        head: list[str] = []
        for line in f:
            head.append(line.rstrip("\r\n"))
            if len(head) == 1 and not line.startswith(CSV_MAGIC + ","):
                break
            if not line.startswith("#"):
                break  # the column header line
        if not head or not head[0].startswith(CSV_MAGIC + ","):
            raise NotRunLogError(
                f"{path}: line 1: not an hhb run log (expected {CSV_MAGIC!r}); "
                "to replay a log from elsewhere, give a channel map with --map"
            )
        if head[-1].startswith("#"):
            raise LogFormatError(f"{path}: no column header line after the comment lines")
        header_rows: dict[str, list[str]] = {}
        value_names: dict[str, dict[int, str]] = {}
        for lineno, row in enumerate(csv.reader(head[:-1]), start=1):
            key = row[0]
            if key == "#value_names":
                if len(row) != 3:
                    raise LogFormatError(
                        f"{path}: line {lineno}: #value_names needs channel and JSON"
                    )
                value_names[row[1]] = _parse_value_names(path, row[2], f"line {lineno}")
            else:
                header_rows[key] = row[1:]
        version = header_rows.get(CSV_MAGIC, [""])[0]
        if version != str(FORMAT_VERSION):
            raise LogFormatError(f"{path}: line 1: run-log format {version!r} not supported")
        dt_s = _parse_dt(path, header_rows.get("#dt_s", [""])[0], "line 2 (#dt_s)")
        try:
            meta = json.loads(header_rows.get("#meta", ["{}"])[0])
        except ValueError as exc:
            raise LogFormatError(f"{path}: #meta is not JSON ({exc})") from exc
        if not isinstance(meta, dict):
            raise LogFormatError(f"{path}: #meta is not a JSON mapping")
        header_lineno = len(head)
        columns = next(csv.reader([head[-1]]))
        if not columns or columns[0] != "tick":
            raise LogFormatError(f"{path}: line {header_lineno}: first column must be 'tick'")
        if len(set(columns)) != len(columns):
            dupes = sorted({c for c in columns if columns.count(c) > 1})
            raise LogFormatError(f"{path}: line {header_lineno}: duplicate columns {dupes}")
        ncol = len(columns)
        units = header_rows.get("#unit")
        kinds = header_rows.get("#kind")
        for key, fields in (("#unit", units), ("#kind", kinds)):
            if fields is None or len(fields) != ncol:
                got = "missing" if fields is None else f"{len(fields)} fields"
                raise LogFormatError(f"{path}: {key} line: expected {ncol} fields, {got}")
        assert units is not None and kinds is not None
        for j in range(1, ncol):
            group, _, name = columns[j].partition(".")
            if group not in GROUPS or not name:
                raise LogFormatError(
                    f"{path}: line {header_lineno}, column {j + 1} {columns[j]!r}: expected "
                    f"group.name with group in {list(GROUPS)}"
                )
            if kinds[j] not in KINDS:
                raise LogFormatError(
                    f"{path}: #kind line, column {columns[j]!r}: kind {kinds[j]!r} not in "
                    f"{list(KINDS)}"
                )
        keep = [0, *(j for j in range(1, ncol) if columns[j].partition(".")[0] in groups)]
        data = _parse_csv_numbers(path, f, header_lineno, columns, keep)
    tick_f = data[:, 0]
    bad = ~np.isfinite(tick_f) | (tick_f != np.rint(tick_f))
    if bad.any():
        i = int(np.argmax(bad))
        raise LogFormatError(
            f"{path}: line {header_lineno + 1 + i}, column 'tick': "
            f"tick {tick_f[i].item()!r} is not an integer"
        )
    log = RunLog(dt_s=dt_s, tick=tick_f.astype(np.int64), meta={str(k): v for k, v in meta.items()})
    for i, j in enumerate(keep[1:], start=1):
        qname = columns[j]
        group, _, name = qname.partition(".")
        values = _convert_kind(path, data[:, i], kinds[j], qname, header_lineno + 1)
        log.add(
            Channel(
                group=cast(Group, group),
                name=name,
                unit=units[j],
                values=values,
                kind=cast(Kind, kinds[j]),
                value_names=value_names.get(qname),
            )
        )
    unknown_vn = sorted(set(value_names) - set(columns))
    if unknown_vn:
        raise LogFormatError(f"{path}: #value_names for unknown channels {unknown_vn}")
    return log


def _parse_dt(path: Path, text: str, where: str) -> float:
    try:
        dt_s = float(text)
    except ValueError:
        raise LogFormatError(f"{path}: {where}: dt_s {text!r} is not a number") from None
    if not (math.isfinite(dt_s) and dt_s > 0):
        raise LogFormatError(f"{path}: {where}: dt_s must be finite and > 0, got {text!r}")
    return dt_s


def _parse_csv_numbers(
    path: Path, f: IO[str], header_lineno: int, columns: list[str], keep: list[int]
) -> np.ndarray:
    """Parse the numeric table after the header line; errors name file, line and column."""
    ncol = len(columns)
    try:
        with warnings.catch_warnings():
            # An empty table is a valid (empty) log, not a warning.
            warnings.simplefilter("ignore", UserWarning)
            # numpy's C parser converts with correct rounding: repr-written floats round-trip.
            data = np.loadtxt(f, delimiter=",", dtype=np.float64, ndmin=2, usecols=keep)
        if data.size == 0:
            data = np.empty((0, len(keep)), dtype=np.float64)
        return data
    except ValueError:
        pass
    # Slow path, only to locate the fault precisely.
    with open(path, encoding="utf-8", newline="") as g:
        for lineno, line in enumerate(g, start=1):
            if lineno <= header_lineno:
                continue
            fields = line.rstrip("\r\n").split(",")
            if len(fields) != ncol:
                raise LogFormatError(
                    f"{path}: line {lineno}: {len(fields)} fields, the header has {ncol}"
                ) from None
            for j, text in enumerate(fields):
                try:
                    float(text)
                except ValueError:
                    raise LogFormatError(
                        f"{path}: line {lineno}, column {columns[j]!r}: {text!r} is not a number"
                    ) from None
    raise LogFormatError(f"{path}: the numeric table cannot be parsed")


def _convert_kind(path: Path, values: np.ndarray, kind: str, qname: str, row0: int) -> np.ndarray:
    if kind == "float":
        return np.ascontiguousarray(values, dtype=np.float64)
    bad = ~np.isfinite(values) | (values != np.rint(values))
    if kind == "bool":
        bad |= (values != 0.0) & (values != 1.0)
    if bad.any():
        i = int(np.argmax(bad))
        allowed = "0 or 1" if kind == "bool" else "an integer"
        raise LogFormatError(
            f"{path}: line {row0 + i}, column {qname!r}: {values[i].item()!r} is not {allowed} "
            f"(channel kind {kind})"
        )
    return values.astype(np.bool_) if kind == "bool" else values.astype(np.int64)


def mdf_header_text(comment: str) -> str:
    """The text of an MDF header comment, whether stored as XML (``<HDcomment><TX>``) or plain."""
    text = comment.strip()
    if text.startswith("<"):
        try:
            root = ET.fromstring(text)
        except ET.ParseError:
            return text
        tx = root.find("TX")
        return (tx.text or "") if tx is not None else ""
    return text


def _read_mf4(path: Path, groups: frozenset[str]) -> RunLog:
    asammdf = import_asammdf()
    try:
        mdf = asammdf.MDF(str(path))
    except Exception as exc:
        raise LogFormatError(f"{path}: not a readable MDF file ({exc})") from exc
    try:
        try:
            header = json.loads(mdf_header_text(mdf.header.comment or ""))
            if not isinstance(header, dict) or "hhb_runlog" not in header:
                raise ValueError("no hhb_runlog key")
        except ValueError:
            raise NotRunLogError(
                f"{path}: MDF header is not an hhb run log; to replay a log from elsewhere, give "
                "a channel map with --map"
            ) from None
        if header["hhb_runlog"] != FORMAT_VERSION:
            raise LogFormatError(f"{path}: run-log format {header['hhb_runlog']!r} not supported")
        dt_s = _parse_dt(path, str(header.get("dt_s", "")), "header dt_s")
        meta = header.get("meta", {})
        tick: np.ndarray | None = None
        channels: list[Channel] = []
        for gi, grp in enumerate(mdf.groups):
            group = grp.channel_group.acq_name
            if group not in GROUPS:
                raise LogFormatError(
                    f"{path}: channel group {gi} is named {group!r}, expected one of {GROUPS}"
                )
            if group not in groups:
                continue
            master = mdf.masters_db.get(gi)
            group_tick: np.ndarray | None = None
            members: list[Channel] = []
            for ci, cn in enumerate(grp.channels):
                if ci == master:
                    continue
                sig = mdf.get(cn.name, group=gi, index=ci, raw=True)
                if cn.name == "tick":
                    group_tick = np.asarray(sig.samples).astype(np.int64)
                    continue
                kind = _mdf_kind(cn.comment or "")
                if kind is None:
                    raise LogFormatError(
                        f"{path}: channel {group}.{cn.name}: comment has no kind=float|int|bool"
                    )
                samples = np.asarray(sig.samples)
                value_names = _mdf_value_names(sig.conversion)
                if kind == "float":
                    values = np.array(samples, dtype=np.float64)
                elif kind == "int":
                    values = samples.astype(np.int64)
                else:
                    values = samples.astype(np.bool_)
                members.append(
                    Channel(
                        group=cast(Group, group),
                        name=cn.name,
                        unit=cn.unit or "",
                        values=values,
                        kind=cast(Kind, kind),
                        value_names=value_names,
                    )
                )
            if group_tick is None:
                raise LogFormatError(f"{path}: channel group {group!r} has no 'tick' channel")
            if tick is None:
                tick = group_tick
            elif not np.array_equal(tick, group_tick):
                raise LogFormatError(
                    f"{path}: channel group {group!r} has a tick axis that differs from the others"
                )
            channels.extend(members)
        log = RunLog(
            dt_s=dt_s,
            tick=tick if tick is not None else np.empty(0, dtype=np.int64),
            meta={str(k): v for k, v in meta.items()},
        )
        for ch in channels:
            log.add(ch)
        return log
    finally:
        mdf.close()


def _mdf_kind(comment: str) -> str | None:
    text = mdf_header_text(comment)
    for part in text.replace(";", " ").split():
        if part.startswith("kind="):
            kind = part.removeprefix("kind=")
            return kind if kind in KINDS else None
    return None


def _mdf_value_names(conversion: Any) -> dict[int, str] | None:
    """Value names of an MDF value-to-text conversion (type 7), else None."""
    if conversion is None or getattr(conversion, "conversion_type", None) != 7:
        return None
    names: dict[int, str] = {}
    n = int(getattr(conversion, "val_param_nr", 0))
    refs = conversion.referenced_blocks
    for i in range(n):
        text = refs.get(f"text_{i}", b"")
        if not isinstance(text, bytes | str):
            # A nested conversion instead of a text; hhb never writes one.
            continue
        value = getattr(conversion, f"val_{i}")
        names[int(value)] = text.decode("utf-8") if isinstance(text, bytes) else text
    return names
