"""Readers of public driving-log formats: each turns a folder into a LogTable of image refs and labels.

A reader only parses the index (CSV, text, HDF5 log); decoding, preprocessing and caching happen once,
in `LogSource`. Labels are converted to the sign convention positive = left and keep their native unit,
named by `LogTable.kind`; `Vehicle.to_curvature` turns them into 1/R. Rows with a missing image or a
label that is not a finite number go to `LogTable.bad` as (origin, reason), origin naming file and row.
"""

from __future__ import annotations

import os
import re
from dataclasses import dataclass, field
from pathlib import Path, PureWindowsPath

import numpy as np
import pandas as pd

from bayesdrive.data.vehicle import LABEL_KINDS
from bayesdrive.errors import DataError, check

H5_SEP = "::"  # an image ref `<file.h5>::<dataset>::<index>` names one frame inside an HDF5 file


@dataclass
class LogTable:
    refs: list[str]
    label: np.ndarray  # native unit (`kind`), positive = left
    kind: str
    drive: np.ndarray
    time_s: np.ndarray
    origin: list[str]  # "<file> row <n>" per frame, for error messages
    tags: dict[str, np.ndarray] = field(default_factory=dict)
    bad: list[tuple[str, str]] = field(default_factory=list)


def _require_root(root: str | None, name: str) -> Path:
    if not root:
        raise DataError(
            f"data.root is not set: point it at a folder of {name} logs (data.root=/path/to/logs)"
        )
    path = Path(root).expanduser().resolve()
    if not path.exists():
        raise DataError(f"data.root {str(path)!r} does not exist")
    return path


def _require_columns(df: pd.DataFrame, needed: list[str], file: Path) -> None:
    missing = [c for c in needed if c not in df.columns]
    if missing:
        raise DataError(
            f"{file}: column {missing[0]!r} is missing (columns: {', '.join(map(str, df.columns))})"
        )


def _numbers(raw: pd.Series, column: str, origin: list[str]) -> tuple[np.ndarray, list[tuple[str, str]]]:
    """Float values of a column, and (origin, reason) for every entry that is not a finite number."""
    values = pd.to_numeric(raw, errors="coerce").to_numpy(dtype=np.float64)
    bad = [
        (origin[i], f"{column} {raw.iloc[i]!r} is not a finite number")
        for i in np.flatnonzero(~np.isfinite(values))
    ]
    return values, bad


def resolve_image(path: str, base: Path, subdirs: tuple[str, ...] = ("IMG",)) -> Path:
    """An image path from a log (relative, absolute or Windows-style) resolved against the log's folder."""
    text = str(path).strip()
    if "\\" not in text and not text.startswith("/") and os.path.isfile(direct := os.path.join(base, text)):
        return Path(direct)  # the common case, without building every candidate
    candidates = []
    if "\\" in text or re.match(r"^[A-Za-z]:", text):  # recorded on Windows
        parts = PureWindowsPath(text).parts
        candidates += [base.joinpath(*parts[-2:]), base / parts[-1]]
    else:
        p = Path(text)
        candidates.append(p if p.is_absolute() else base / p)
        if p.is_absolute():  # recorded on another machine: keep the folder's own copy
            candidates += [base.joinpath(*p.parts[-2:]), base / p.name]
    name = candidates[-1].name
    candidates += [base / d / name for d in subdirs]
    return next((c for c in candidates if c.exists()), candidates[0])


def _finish(
    refs: list[str],
    label: np.ndarray,
    kind: str,
    drive: np.ndarray,
    time_s: np.ndarray,
    origin: list[str],
    bad: list[tuple[str, str]],
    tags: dict[str, np.ndarray] | None = None,
) -> LogTable:
    """Drop rows with a bad label or a missing image, keeping the reasons."""
    bad_rows = {o for o, _ in bad}
    keep = np.ones(len(refs), dtype=bool)
    for i, (ref, o) in enumerate(zip(refs, origin, strict=True)):
        if o in bad_rows:
            keep[i] = False
        elif H5_SEP not in ref and not os.path.isfile(ref):  # os.path: pathlib costs seconds per 1e5 rows
            bad.append((o, f"image {ref} not found"))
            keep[i] = False
    idx = np.flatnonzero(keep)
    return LogTable(
        refs=[refs[i] for i in idx],
        label=np.asarray(label, np.float64)[idx],
        kind=kind,
        drive=np.asarray(drive).astype(str)[idx],
        time_s=np.asarray(time_s, np.float64)[idx],
        origin=[origin[i] for i in idx],
        tags={k: np.asarray(v).astype(str)[idx] for k, v in (tags or {}).items()},
        bad=bad,
    )


_SIM_COLUMNS = ["center", "left", "right", "steering", "throttle", "brake", "speed"]
_SIM_TIME = re.compile(r"(\d{4})_(\d{2})_(\d{2})_(\d{2})_(\d{2})_(\d{2})_(\d{3})")


@dataclass(frozen=True)
class UdacitySim:
    """`driving_log.csv` (any folder below root) of the Udacity simulator; one drive per CSV.

    `steering` is normalised to [-1, 1], positive = right; times `Vehicle.max_wheel_angle_deg` it is the
    road-wheel angle. Side cameras get `correction` (normalised units) toward the centre of the road.
    """

    root: str | None = None
    cameras: tuple[str, ...] = ("center",)
    correction: float = 0.2
    hz: float = 10.0  # frame rate assumed where a file name carries no timestamp

    def read(self) -> LogTable:
        root = _require_root(self.root, "Udacity simulator")
        csvs = [root] if root.is_file() else sorted(root.rglob("driving_log.csv"))
        if not csvs:
            raise DataError(f"no driving_log.csv under {root}")
        parts = [self._read_csv(c) for c in csvs]
        return _concat(parts)

    def _read_csv(self, file: Path) -> LogTable:
        first = file.open().readline()
        fields = first.split(",")
        header = len(fields) < 4 or not _is_number(fields[3])  # a header names columns: no number there
        df = pd.read_csv(
            file,
            header=0 if header else None,
            dtype=str,
            skipinitialspace=True,
            names=None if header else _SIM_COLUMNS[: first.count(",") + 1],
            keep_default_na=False,
        )
        df.columns = [str(c).strip() for c in df.columns]
        for cam in self.cameras:
            if cam not in ("center", "left", "right"):
                raise DataError(f"data.source.reader.cameras: {cam!r} is not one of center, left, right")
        _require_columns(df, [*self.cameras, "steering"], file)
        line0 = 2 if header else 1
        origin_rows = [f"{file} row {line0 + i}" for i in range(len(df))]
        steering, bad = _numbers(df["steering"], "steering", origin_rows)
        refs, label, time_s, origin, camera = [], [], [], [], []
        for cam in self.cameras:
            shift = {"center": 0.0, "left": self.correction, "right": -self.correction}[cam]
            for i, name in enumerate(df[cam]):
                path = resolve_image(name, file.parent)
                refs.append(str(path))
                label.append(-(steering[i] + shift))  # simulator: + = right; ours: + = left
                m = _SIM_TIME.search(path.name)
                time_s.append(_stamp(m) if m else i / self.hz)
                origin.append(origin_rows[i] if cam == "center" else f"{origin_rows[i]} ({cam})")
                camera.append(cam)
        bad = [(o if cam == "center" else f"{o} ({cam})", r) for cam in self.cameras for o, r in bad]
        drive = np.full(len(refs), file.parent.name)
        return _finish(
            refs,
            np.asarray(label),
            "normalised",
            drive,
            np.asarray(time_s),
            origin,
            bad,
            {"camera": np.asarray(camera)},
        )


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def _stamp(m: re.Match[str]) -> float:
    y, mo, d, h, mi, s, ms = (int(g) for g in m.groups())
    return float(pd.Timestamp(year=y, month=mo, day=d, hour=h, minute=mi, second=s).timestamp()) + ms / 1000


def _concat(parts: list[LogTable]) -> LogTable:
    tag_keys = sorted(set().union(*(p.tags for p in parts)))
    return LogTable(
        refs=[r for p in parts for r in p.refs],
        label=np.concatenate([p.label for p in parts]),
        kind=parts[0].kind,
        drive=np.concatenate([p.drive for p in parts]),
        time_s=np.concatenate([p.time_s for p in parts]),
        origin=[o for p in parts for o in p.origin],
        tags={k: np.concatenate([p.tags.get(k, np.full(len(p.refs), "")) for p in parts]) for k in tag_keys},
        bad=[b for p in parts for b in p.bad],
    )


@dataclass(frozen=True)
class UdacityCh2:
    """Udacity Challenge 2: `interpolated.csv` per drive folder, or the evaluation layout
    (`frame_id,steering_angle[,public]`, images `center/<frame_id>.jpg`). Angles: steering wheel, rad,
    positive = left. Side cameras get `correction` (rad of steering wheel) toward the road's centre.
    """

    root: str | None = None
    cameras: tuple[str, ...] = ("center",)
    correction: float = 0.1

    def read(self) -> LogTable:
        root = _require_root(self.root, "Udacity Challenge 2")
        interpolated = sorted(root.rglob("interpolated.csv"))
        if interpolated:
            return _concat([self._interpolated(f) for f in interpolated])
        evaluation = [f for f in sorted(root.rglob("*.csv")) if "frame_id" in f.open().readline()]
        if not evaluation:
            raise DataError(f"no interpolated.csv or evaluation CSV (frame_id,steering_angle) under {root}")
        return _concat([self._evaluation(f) for f in evaluation])

    def _interpolated(self, file: Path) -> LogTable:
        df = pd.read_csv(file, dtype=str, skipinitialspace=True, keep_default_na=False)
        _require_columns(df, ["timestamp", "frame_id", "filename", "angle"], file)
        wanted = {f"{c}_camera": c for c in self.cameras}
        df = df[df["frame_id"].isin(list(wanted))].reset_index()
        origin = [f"{file} row {int(i) + 2}" for i in df["index"]]
        angle, bad = _numbers(df["angle"], "angle", origin)
        stamp, bad_t = _numbers(df["timestamp"], "timestamp", origin)
        cams = df["frame_id"].map(wanted).to_numpy()
        shift = np.select([cams == "left", cams == "right"], [-self.correction, self.correction], 0.0)
        refs = [str(resolve_image(f, file.parent, ("center", "left", "right"))) for f in df["filename"]]
        return _finish(
            refs,
            angle + shift,
            "wheel_angle_rad",
            np.full(len(df), file.parent.name),
            np.nan_to_num(stamp) / 1e9,
            origin,
            bad + bad_t,
            {"camera": cams},
        )

    def _evaluation(self, file: Path) -> LogTable:
        df = pd.read_csv(file, dtype=str, skipinitialspace=True, keep_default_na=False)
        _require_columns(df, ["frame_id", "steering_angle"], file)
        origin = [f"{file} row {i + 2}" for i in range(len(df))]
        angle, bad = _numbers(df["steering_angle"], "steering_angle", origin)
        stamp = pd.to_numeric(df["frame_id"], errors="coerce").to_numpy(dtype=np.float64)
        folder = str(file.parent / "center")
        refs = [os.path.join(folder, f"{f.strip()}.jpg") for f in df["frame_id"]]
        time_s = np.where(np.isfinite(stamp), stamp / 1e9, np.arange(len(df)) / 20.0)
        return _finish(
            refs,
            angle,
            "wheel_angle_rad",
            np.full(len(df), file.parent.name),
            time_s,
            origin,
            bad,
            {"camera": np.full(len(df), "center")},
        )


@dataclass(frozen=True)
class Sully:
    """Sully Chen's driving dataset: `data.txt` lines `<file>.jpg <angle_deg>[,<date> <time>]`.

    The angle is the steering-wheel angle in degrees; `sign` -1 (the default) reads positive as right.
    """

    root: str | None = None
    index: str = "data.txt"
    sign: float = -1.0
    hz: float = 30.0

    def read(self) -> LogTable:
        root = _require_root(self.root, "Sully Chen driving")
        file = root / self.index if root.is_dir() else root
        if not file.is_file():
            raise DataError(f"{file} not found (the dataset's index of <file>.jpg <angle>)")
        names, raw, stamps, origin = [], [], [], []
        for n, line in enumerate(file.read_text().splitlines(), start=1):
            if not line.strip():
                continue
            fields = line.strip().split(maxsplit=1)
            origin.append(f"{file} row {n}")
            names.append(fields[0])
            value, _, when = (fields[1] if len(fields) > 1 else "").partition(",")
            raw.append(value.strip())
            stamps.append(when.strip())
        if not names:
            raise DataError(f"{file} has no rows")
        angle, bad = _numbers(pd.Series(raw), "angle", origin)
        when = pd.to_datetime(pd.Series(stamps), errors="coerce")
        dated = when.notna().to_numpy()
        time_s = np.where(
            dated,
            (when - pd.Timestamp(0)).dt.total_seconds().fillna(0.0).to_numpy(),
            np.arange(len(names)) / self.hz,
        )
        drive = np.where(dated, when.dt.strftime("%Y-%m-%d").fillna("").to_numpy(), file.parent.name)
        refs = [str(file.parent / name) for name in names]
        return _finish(refs, self.sign * angle, "wheel_angle_deg", drive, time_s, origin, bad)


@dataclass(frozen=True)
class Comma:
    """comma.ai 2016 research set: `camera/<drive>.h5` (X: N,3,160,320 uint8, 20 Hz) and `log/<drive>.h5`
    (`steering_angle` in degrees of steering wheel, `speed`, `cam1_ptr` at 100 Hz). A camera frame takes
    the mean steering of the log rows pointing at it; frames no log row points at are left out.
    """

    root: str | None = None
    sign: float = 1.0
    hz: float = 20.0

    def read(self) -> LogTable:
        import h5py

        root = _require_root(self.root, "comma.ai research")
        cameras = sorted((root / "camera").glob("*.h5"))
        if not cameras:
            raise DataError(f"no camera/<drive>.h5 under {root}")
        parts = []
        for cam in cameras:
            log_file = root / "log" / cam.name
            if not log_file.is_file():
                raise DataError(f"{cam}: its log {log_file} is missing")
            with h5py.File(cam, "r") as f:
                if "X" not in f:
                    raise DataError(f"{cam}: dataset 'X' is missing")
                n = len(f["X"])
            with h5py.File(log_file, "r") as f:
                for key in ("steering_angle", "cam1_ptr"):
                    if key not in f:
                        raise DataError(f"{log_file}: dataset {key!r} is missing")
                steer = np.asarray(f["steering_angle"], dtype=np.float64)
                ptr = np.asarray(f["cam1_ptr"], dtype=np.float64)
            frame = np.floor(ptr).astype(np.int64)
            ok = (frame >= 0) & (frame < n)
            counts = np.bincount(frame[ok], minlength=n)
            sums = np.bincount(frame[ok], weights=steer[ok], minlength=n)
            idx = np.flatnonzero(counts)
            angle = sums[idx] / counts[idx]
            origin = [f"{cam} frame {i}" for i in idx]
            bad = [
                (origin[j], f"steering_angle {angle[j]!r} is not a finite number")
                for j in np.flatnonzero(~np.isfinite(angle))
            ]
            refs = [f"{cam}{H5_SEP}X{H5_SEP}{i}" for i in idx]
            parts.append(
                _finish(
                    refs,
                    self.sign * angle,
                    "wheel_angle_deg",
                    np.full(len(idx), cam.stem),
                    idx / self.hz,
                    origin,
                    bad,
                )
            )
        return _concat(parts)


@dataclass(frozen=True)
class Manifest:
    """A CSV or Parquet table: an image column, a label column of `label_kind` (positive = left, or set
    `sign: -1`), optional timestamp (s) and drive columns, and condition-tag columns.
    """

    root: str | None = None  # the manifest file, or a folder holding manifest.csv / manifest.parquet
    image_column: str = "image"
    label_column: str = "label"
    label_kind: str = "curvature"
    sign: float = 1.0
    timestamp_column: str | None = None
    drive_column: str | None = None
    tag_columns: tuple[str, ...] = ()
    hz: float = 20.0

    def read(self) -> LogTable:
        if self.label_kind not in LABEL_KINDS:
            raise DataError(
                f"data.source.reader.label_kind must be one of {', '.join(LABEL_KINDS)}, "
                f"got {self.label_kind!r}"
            )
        path = _require_root(self.root, "manifest")
        if path.is_dir():
            found = [p for p in (path / "manifest.parquet", path / "manifest.csv") if p.exists()]
            if not found:
                raise DataError(f"no manifest.csv or manifest.parquet in {path}")
            path = found[0]
        if path.suffix == ".parquet":
            df = pd.read_parquet(path).astype(str)
        else:
            df = pd.read_csv(path, dtype=str, skipinitialspace=True, keep_default_na=False)
        optional = [c for c in (self.timestamp_column, self.drive_column) if c]
        _require_columns(df, [self.image_column, self.label_column, *optional, *self.tag_columns], path)
        line0 = 2 if path.suffix != ".parquet" else 0
        origin = [f"{path} row {i + line0}" for i in range(len(df))]
        label, bad = _numbers(df[self.label_column], self.label_column, origin)
        if self.timestamp_column:
            time_s, bad_t = _numbers(df[self.timestamp_column], self.timestamp_column, origin)
            bad += bad_t
        else:
            time_s = np.arange(len(df)) / self.hz
        drive = df[self.drive_column].to_numpy() if self.drive_column else np.full(len(df), path.stem)
        refs = [str(resolve_image(p, path.parent, ())) for p in df[self.image_column]]
        tags = {c: df[c].to_numpy() for c in self.tag_columns}
        return _finish(
            refs, self.sign * label, self.label_kind, drive, np.nan_to_num(time_s), origin, bad, tags
        )


_K2K19_STEER = ("processed_log", "CAN", "steering_angle")


@dataclass(frozen=True)
class Comma2k19:
    """comma2k19 (comma.ai, 2019): `<dongle>|<time>/<segment>/video.hevc` (1164x874, 20 Hz) beside
    `global_pose/frame_times` and `processed_log/CAN/steering_angle/{t,value}` (numpy files, boot time in
    s; steering-wheel angle in deg, ~100 Hz). A frame takes the angle interpolated at its time; one further
    than `max_gap_s` from every CAN sample is bad. Root may be a chunk, a route or one segment; the
    segments of a route are one drive, so a time split keeps them contiguous.
    """

    root: str | None = None
    sign: float = 1.0
    max_gap_s: float = 0.1

    def read(self) -> LogTable:
        check(self.max_gap_s > 0, "data.source.reader.max_gap_s", "> 0", self.max_gap_s)
        root = _require_root(self.root, "comma2k19")
        videos = sorted(root.rglob("video.hevc"), key=_segment_key)
        if not videos:
            raise DataError(f"no <route>/<segment>/video.hevc under {root}")
        return _concat([self._segment(v) for v in videos])

    def _segment(self, video: Path) -> LogTable:
        seg = video.parent
        frame_t = _numpy_file(seg / "global_pose" / "frame_times")
        can_t = _numpy_file(seg.joinpath(*_K2K19_STEER, "t"))
        angle = _numpy_file(seg.joinpath(*_K2K19_STEER, "value"))
        if len(can_t) != len(angle):
            raise DataError(f"{seg.joinpath(*_K2K19_STEER)}: t has {len(can_t)} samples, value {len(angle)}")
        order = np.argsort(can_t, kind="stable")  # np.interp needs ascending sample times
        can_t, angle = can_t[order], angle[order]
        label = np.interp(frame_t, can_t, angle) if len(can_t) else np.full(len(frame_t), np.nan)
        gap = _nearest_gap(can_t, frame_t)
        origin = [f"{seg} frame {i}" for i in range(len(frame_t))]
        ok = np.isfinite(frame_t) & (gap <= self.max_gap_s) & np.isfinite(label)
        bad = [(origin[i], self._reason(frame_t[i], gap[i], label[i])) for i in np.flatnonzero(~ok)]
        return _finish(
            [f"{video}{H5_SEP}{i}" for i in range(len(frame_t))],  # video refs: bayesdrive.data.video
            self.sign * label,
            "wheel_angle_deg",
            np.full(len(frame_t), seg.parent.name),
            np.nan_to_num(frame_t),
            origin,
            bad,
            {"segment": np.full(len(frame_t), seg.name)},
        )

    def _reason(self, time_s: float, gap: float, label: float) -> str:
        if not np.isfinite(time_s):
            return f"frame_times {float(time_s)!r} is not a finite number"
        if not gap <= self.max_gap_s:
            return f"the nearest CAN steering_angle sample is {gap:.3f} s away (max_gap_s {self.max_gap_s})"
        return f"steering_angle {float(label)!r} is not a finite number"


def _segment_key(video: Path) -> tuple[str, int, str]:
    """Route, then segment number: segment 10 after segment 9."""
    seg = video.parent.name
    return (str(video.parent.parent), int(seg) if seg.isdigit() else -1, seg)


def _numpy_file(file: Path) -> np.ndarray:
    """A 1-D float array from a numpy file (comma2k19's have no `.npy` suffix); (N, 1) is flattened."""
    if not file.is_file():
        raise DataError(f"{file} is missing")
    try:
        values = np.load(file, allow_pickle=False)
    except (OSError, ValueError) as err:
        raise DataError(f"{file} is not a numpy array file ({err})") from err
    values = np.asarray(values, dtype=np.float64)
    if values.ndim > 1 and values.shape[1:] == (1,) * (values.ndim - 1):
        values = values.reshape(-1)
    if values.ndim != 1:
        raise DataError(f"{file}: expected one value per sample, got shape {values.shape}")
    return values


def _nearest_gap(times: np.ndarray, at: np.ndarray) -> np.ndarray:
    """Seconds from each of `at` to the nearest of the ascending `times` (inf when there are none)."""
    if not len(times):
        return np.full(len(at), np.inf)
    i = np.searchsorted(times, at)
    before = times[np.clip(i - 1, 0, len(times) - 1)]
    after = times[np.clip(i, 0, len(times) - 1)]
    return np.minimum(np.abs(at - before), np.abs(after - at))
