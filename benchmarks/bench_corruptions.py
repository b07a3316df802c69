"""Cost of each image corruption family on one real 640x480 Challenge 2 frame (docs/DATA.md, "Corruptions").

    python benchmarks/bench_corruptions.py                       # the first frame of the shared CH2 drive
    python benchmarks/bench_corruptions.py --image FRAME.jpg --severity 5 --repeat 3

Times each family once per repeat (after one untimed call, which pays imports and numba's compile) at one
severity, in this process with numpy's threads as set; prints a Markdown table and asserts nothing.
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

import numpy as np
from PIL import Image

from bayesdrive.data.corruptions import FAMILIES, corrupt

CH2 = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "udacity-ch2-first-half" / "center"


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument(
        "--image", type=Path, default=None, help="an RGB frame (default: the first CH2 frame)"
    )
    parser.add_argument("--severity", type=int, default=3)
    parser.add_argument("--repeat", type=int, default=1)
    args = parser.parse_args()
    path = args.image or min(CH2.glob("*.jpg"))
    image = np.asarray(Image.open(path).convert("RGB"))
    size = f"{image.shape[1]}x{image.shape[0]}"
    print(f"{path.name}: {size}, severity {args.severity}, load {os.getloadavg()[0]:.1f}")
    print("| family | s / frame |\n| --- | --- |")
    for name in FAMILIES:
        corrupt(image, name, args.severity, 0)  # imports, numba's compile
        start = time.perf_counter()
        for r in range(args.repeat):
            corrupt(image, name, args.severity, r + 1)
        print(f"| {name} | {(time.perf_counter() - start) / args.repeat:.3f} |")


if __name__ == "__main__":
    main()
