"""Small driving logs in every supported format, written by the tests themselves."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

SHARED = Path(__file__).resolve().parents[2].parent / "shared" / "data"


def shared_sample(name: str) -> Path:
    """A real sample beside the project, or a skip saying why it is absent."""
    path = SHARED / name
    if not path.is_dir():
        pytest.skip(
            f"real sample {path} is absent (it lives beside the project on development machines only)"
        )
    return path


def write_jpeg(path: Path, width: int, height: int, seed: int = 0) -> None:
    rng = np.random.default_rng(seed)
    base = np.linspace(0, 255, width, dtype=np.float64)[None, :, None] * np.ones((height, 1, 3))
    image = np.clip(base + rng.normal(0, 20, (height, width, 3)), 0, 255).astype(np.uint8)
    path.parent.mkdir(parents=True, exist_ok=True)
    Image.fromarray(image).save(path, quality=80)


def sim_stamp(i: int) -> str:
    """A simulator file-name timestamp, one second apart per frame."""
    minute, second = divmod(i, 60)
    return f"2016_12_01_13_{30 + minute:02d}_{second:02d}_287"


def write_sim_log(
    root: Path,
    n: int = 40,
    header: bool = True,
    style: str = "relative",
    steering: Sequence[str] | None = None,
    cameras: Sequence[str] = ("center",),
) -> Path:
    """`driving_log.csv` + IMG/ of the Udacity simulator (320x160), paths in `style`: relative, absolute,
    windows. Fields after the first start with a space, like the real logs."""
    root.mkdir(parents=True, exist_ok=True)
    rows = []
    for i in range(n):
        names = {}
        for cam in ("center", "left", "right"):
            rel = f"IMG/{cam}_{sim_stamp(i)}.jpg"
            if cam in cameras:
                write_jpeg(root / rel, 320, 160, seed=i)
            names[cam] = {
                "relative": rel,
                "absolute": str(root / rel),
                "windows": "C:\\Users\\me\\Desktop\\data\\" + rel.replace("/", "\\"),
            }[style]
        value = steering[i] if steering is not None else f"{0.3 * np.sin(i / 5):.4f}"
        rows.append(f"{names['center']}, {names['left']}, {names['right']}, {value}, 0.5, 0, 20.1")
    text = ("center,left,right,steering,throttle,brake,speed\n" if header else "") + "\n".join(rows) + "\n"
    (root / "driving_log.csv").write_text(text)
    return root


def write_ch2_interpolated(root: Path, n: int = 30) -> Path:
    drive = root / "HMB_1"
    lines = ["index,timestamp,width,height,frame_id,filename,angle,torque,speed,lat,long,alt"]
    for i in range(n):
        stamp = 1479424215880976321 + i * 500_000_000  # 2 Hz: a short drive still spans 15 s
        for cam in ("center", "left"):
            name = f"{cam}/{stamp}.jpg"
            write_jpeg(drive / name, 64, 48, seed=i)
            lines.append(
                f"{len(lines) - 1},{stamp},640,480,{cam}_camera,{name},{0.1 * np.sin(i / 4):.5f},"
                "0.1,10.0,37.4,-122.1,-10.0"
            )
    (drive / "interpolated.csv").write_text("\n".join(lines) + "\n")
    return root


def write_ch2_evaluation(root: Path, n: int = 30, size: tuple[int, int] = (64, 48)) -> Path:
    lines = ["frame_id,steering_angle,public"]
    for i in range(n):
        stamp = 1479425441182877835 + i * 500_000_000
        write_jpeg(root / "center" / f"{stamp}.jpg", *size, seed=i)
        lines.append(f"{stamp},{-0.05 * i:.4f},{i % 2}")
    (root / "CH2_final_evaluation.csv").write_text("\n".join(lines) + "\n")
    return root


def write_sully(root: Path, n: int = 30, dated: bool = False) -> Path:
    lines = []
    for i in range(n):
        write_jpeg(root / f"{i}.jpg", 91, 52, seed=i)
        when = f",2018-10-01 12:00:{i:02d}.000" if dated else ""
        lines.append(f"{i}.jpg {10.0 * np.sin(i / 4):.3f}{when}")
    (root / "data.txt").write_text("\n".join(lines) + "\n")
    return root


def write_comma(root: Path, drives: Sequence[str] = ("d1", "d2", "d3", "d4"), frames: int = 12) -> Path:
    import h5py

    for k, name in enumerate(drives):
        (root / "camera").mkdir(parents=True, exist_ok=True)
        (root / "log").mkdir(parents=True, exist_ok=True)
        rng = np.random.default_rng(k)
        with h5py.File(root / "camera" / f"{name}.h5", "w") as f:
            f["X"] = rng.integers(0, 255, (frames, 3, 160, 320), dtype=np.uint8)
        rows = frames * 5  # 100 Hz log against 20 Hz camera
        with h5py.File(root / "log" / f"{name}.h5", "w") as f:
            f["steering_angle"] = np.repeat(np.arange(frames, dtype=np.float64) * (k + 1), 5)
            f["speed"] = np.full(rows, 20.0)
            f["cam1_ptr"] = np.repeat(np.arange(frames, dtype=np.float64), 5)
    return root


def write_manifest(root: Path, n: int = 30, parquet: bool = False) -> Path:
    import pandas as pd

    images = []
    for i in range(n):
        write_jpeg(root / "frames" / f"{i:03d}.png", 200, 66, seed=i)
        images.append(f"frames/{i:03d}.png")
    df = pd.DataFrame(
        {
            "image": images,
            "k": [0.01 * np.sin(i / 3) for i in range(n)],
            "t": np.arange(n) * 0.5,
            "weather": ["rain" if i % 3 == 0 else "clear" for i in range(n)],
        }
    )
    path = root / ("manifest.parquet" if parquet else "manifest.csv")
    if parquet:
        df.to_parquet(path)
    else:
        df.to_csv(path, index=False)
    return path


def load_log(
    reader,
    cache: Path,
    *,
    vehicle=None,
    crop: tuple[int, int] = (0, 0),
    on_bad_frame: str = "error",
    split=None,
    workers: int = 1,
    size: tuple[int, int] = (66, 200),
):
    """The FrameSet `LogSource` gives for `reader` (small blocks so short fixtures fill every split)."""
    from bayesdrive.data import LogSource, Vehicle
    from bayesdrive.data.preprocess import Preprocess
    from bayesdrive.data.splits import SplitSpec

    source = LogSource(
        reader=reader,
        vehicle=vehicle or Vehicle(),
        on_bad_frame=on_bad_frame,
        workers=workers,
        preprocess=Preprocess(crop_top=crop[0], crop_bottom=crop[1], height=size[0], width=size[1]),
        split=split or SplitSpec(by="time", block_s=2.0, gap_s=0.6),
    )
    return source.load(str(cache))


K2K19_ROUTE = "99c94dc769b5d96e|2018-07-09--13-22-39"
K2K19_BOOT_S = 1000.0  # boot time of the route's first frame


def k2k19_colour(segment: int, frame: int) -> tuple[int, int, int]:
    """A flat colour per frame, 18 levels from its neighbours in red and green: HEVC keeps them apart."""
    return (20 + 18 * frame, 235 - 18 * frame, (40 + 60 * segment + 9 * frame) % 256)


def write_hevc(
    path: Path, colours: Sequence[tuple[int, int, int]], size: tuple[int, int] = (128, 96)
) -> Path:
    """A raw HEVC elementary stream (like comma2k19's video.hevc), one flat-colour frame per colour."""
    av = pytest.importorskip("av", reason="PyAV (the `data` extra) writes and reads the HEVC fixtures")
    if "libx265" not in av.codecs_available:
        pytest.skip("this PyAV build has no libx265 encoder for the HEVC fixtures")
    path.parent.mkdir(parents=True, exist_ok=True)
    width, height = size
    with av.open(str(path), "w", format="hevc") as out:
        stream = out.add_stream("libx265", rate=20)
        stream.width, stream.height, stream.pix_fmt = width, height, "yuv420p"
        stream.options = {"x265-params": "log-level=none"}
        for colour in colours:
            image = np.empty((height, width, 3), np.uint8)
            image[:] = colour
            out.mux(stream.encode(av.VideoFrame.from_ndarray(image, format="rgb24")))
        out.mux(stream.encode())
    return path


def k2k19_steering(t: np.ndarray) -> np.ndarray:
    """The fixture's CAN steering angle (deg): 0.5 deg per 10 ms sample, linear in boot time."""
    return 50.0 * (t - K2K19_BOOT_S)


def write_comma2k19(
    root: Path,
    segments: Sequence[int] = (0, 1),
    frames: int = 12,
    gap_at: tuple[int, int] | None = None,
) -> Path:
    """A comma2k19 route: per segment video.hevc (128x96), frame_times at 20 Hz continuing across
    segments, CAN steering_angle and speed at 100 Hz 4 ms after the frame clock. `gap_at` (segment,
    frame) drops the CAN samples within 0.12 s of that frame. Returns the route's folder."""
    route = root / "Chunk_3" / K2K19_ROUTE
    for k, seg in enumerate(segments):
        folder = route / str(seg)
        write_hevc(folder / "video.hevc", [k2k19_colour(k, i) for i in range(frames)])
        frame_t = K2K19_BOOT_S + (k * frames + np.arange(frames)) / 20.0
        can_t = np.arange(frame_t[0] - 0.05 + 0.004, frame_t[-1] + 0.05, 0.01)
        if gap_at is not None and gap_at[0] == seg:
            can_t = can_t[np.abs(can_t - frame_t[gap_at[1]]) >= 0.12]
        arrays = {
            "global_pose/frame_times": frame_t,
            "processed_log/CAN/steering_angle/t": can_t,
            "processed_log/CAN/steering_angle/value": k2k19_steering(can_t),
            "processed_log/CAN/speed/t": can_t,
            "processed_log/CAN/speed/value": np.full((len(can_t), 1), 29.0),  # (N, 1) like the real files
        }
        for name, values in arrays.items():
            (folder / name).parent.mkdir(parents=True, exist_ok=True)
            with open(folder / name, "wb") as f:  # np.save on a path would append `.npy`
                np.save(f, values)
    return route
