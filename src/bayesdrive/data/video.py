"""Frames of a video file, by index: the image refs of video logs (comma2k19's `video.hevc`).

A ref `<file>::<index>` names frame `index` of a video in decoding order (an HDF5 ref has three parts,
a video ref two). A raw HEVC elementary stream has no container index and no reliable timestamps, so
frames are counted as they are decoded, never sought by time; the stream is decoded once, front to back,
and only the frames asked for are converted to RGB.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from pathlib import Path

import numpy as np

from bayesdrive.data.readers import H5_SEP

VIDEO_SUFFIXES = (".hevc", ".h265", ".mp4", ".mkv")


def video_ref(file: str | Path, index: int) -> str:
    return f"{file}{H5_SEP}{int(index)}"


def is_video_ref(ref: str) -> bool:
    """`<file>::<index>` with a video suffix (an HDF5 ref `<file>::<dataset>::<index>` is not one)."""
    parts = ref.split(H5_SEP)
    return len(parts) == 2 and parts[1].isdigit() and Path(parts[0]).suffix.lower() in VIDEO_SUFFIXES


def split_video_ref(ref: str) -> tuple[str, int]:
    if not is_video_ref(ref):
        raise ValueError(f"{ref!r} is not a video frame ref (<file.hevc>{H5_SEP}<index>)")
    file, index = ref.split(H5_SEP)
    return file, int(index)


def decode_frames(file: str, indices: Sequence[int]) -> Iterator[np.ndarray]:
    """RGB uint8 (H, W, 3) frames `indices` (ascending; repeats allowed) of `file`, in that order.

    Frames before a fault are still yielded: an index past the end raises ValueError once the stream ends,
    so a caller can keep the frames it got. A file PyAV cannot open or decode raises ValueError (a missing
    file FileNotFoundError), naming the file.
    """
    wanted = [int(i) for i in indices]
    if (np.asarray(wanted) < 0).any() or (np.diff(wanted) < 0).any():
        raise ValueError(f"{file}: frame indices must be ascending and >= 0, got {wanted[:8]}")
    return _decode(file, wanted)


def _decode(file: str, wanted: list[int]) -> Iterator[np.ndarray]:
    import av

    if not wanted:
        return
    try:
        container = av.open(file)
    except FileNotFoundError:
        raise
    except (av.error.FFmpegError, OSError) as err:
        raise ValueError(f"{file}: PyAV cannot open it ({err})") from err
    with container:
        if not container.streams.video:
            raise ValueError(f"{file}: no video stream")
        stream = container.streams.video[0]
        stream.thread_type = "AUTO"  # frame and slice threads over the free cores
        pos, count = 0, 0
        try:
            for count, frame in enumerate(container.decode(stream), start=1):
                if wanted[pos] == count - 1:
                    rgb = frame.to_ndarray(format="rgb24")
                    yield rgb
                    pos += 1
                    while pos < len(wanted) and wanted[pos] == count - 1:  # a repeat: its own copy
                        yield rgb.copy()
                        pos += 1
                    if pos == len(wanted):
                        return
        except av.error.FFmpegError as err:
            raise ValueError(f"{file}: frame {count} cannot be decoded ({err})") from err
    raise ValueError(f"{file}: frame {wanted[pos]} is past the end of the video ({count} frames)")
