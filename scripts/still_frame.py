"""One frame of a usv-mj video as a PNG: ``python scripts/still_frame.py VIDEO.mp4 T OUT.png``.

T is the video time [s] (frame round(T * fps)); used for the README's still of otter_waves:

    usv-mj run scenarios/otter_waves.toml --duration 16 --out runs/otter_waves --video --force
    python scripts/still_frame.py runs/otter_waves/video.mp4 15 docs/figures/otter_waves.png
"""
import sys

import imageio_ffmpeg
import matplotlib
import numpy as np

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def main(video: str, t: float, out: str) -> None:
    frames = imageio_ffmpeg.read_frames(video)
    meta = next(frames)
    (w, h), index = meta["size"], int(round(t * meta["fps"]))
    for i, buf in enumerate(frames):
        if i == index:
            plt.imsave(out, np.frombuffer(buf, np.uint8).reshape(h, w, 3))
            print(f"wrote {out}: frame {i} (t = {i / meta['fps']:.2f} s) of {video}")
            return
    sys.exit(f"{video}: no frame at t = {t} s")


if __name__ == "__main__":
    if len(sys.argv) != 4:
        sys.exit(__doc__)
    main(sys.argv[1], float(sys.argv[2]), sys.argv[3])
