"""Movies from numbered PNG frames: MP4 (imageio-ffmpeg) and GIF."""
from __future__ import annotations

import numpy as np

from ..io.atomic import atomic_path


def _read(frames):
    import imageio.v3 as iio
    for f in frames:
        yield iio.imread(f)


def write_mp4(path: str, frames, fps: float):
    """H.264 MP4 of the frame files at ``fps`` (frame size rounded down to even pixels)."""
    import imageio.v2 as imageio
    with atomic_path(path, ".mp4") as tmp:
        writer = imageio.get_writer(tmp, format="FFMPEG", fps=fps, codec="libx264", quality=7,
                                    macro_block_size=2, ffmpeg_log_level="error")
        try:
            for img in _read(frames):
                h, w = img.shape[0] // 2 * 2, img.shape[1] // 2 * 2
                writer.append_data(np.ascontiguousarray(img[:h, :w, :3]))
        finally:
            writer.close()
    return path


def write_gif(path: str, frames, fps: float, scale: int = 2):
    """Looping GIF of the frames at ``fps``, every ``scale``-th pixel (smaller file)."""
    import imageio.v3 as iio
    images = [img[::scale, ::scale, :3] for img in _read(frames)]
    with atomic_path(path, ".gif") as tmp:
        iio.imwrite(tmp, np.stack(images), extension=".gif", duration=1000.0 / fps, loop=0)
    return path
