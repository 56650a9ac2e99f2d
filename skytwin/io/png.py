"""PNG encoding for dataset images, with the filter chosen per image type (docs/DESIGN.md, "Findings about
the libraries").

Measured on rendered frames of the `default` scenario (640×480, zlib level 1, one thread, on 2 cores under
other load, so ±20 %): per frame, time and size —

    RGB   default filters + default strategy  30 ms  497 kB
    RGB   default filters + RLE               27 ms  439 kB
    RGB   UP filter + RLE  (chosen)           16 ms  491 kB
    RGB   no filter + RLE                     12 ms  746 kB
    depth default filters                     25 ms  269 kB
    depth SUB filter                          11 ms  226 kB
    depth no filter + RLE  (chosen)            5 ms  222 kB

Depth with sensor noise predicts badly from its neighbours, so no filter plus RLE is both fastest and
about as small as any. OpenCV releases the GIL while encoding, so a thread pool of `workers` threads
encodes frames in parallel with the render.
"""

from __future__ import annotations

from concurrent.futures import Future, ThreadPoolExecutor

import cv2
import numpy as np

from skytwin.core.errors import DatasetError

#: cv2.imencode parameters per image type
RGB_PARAMS = [cv2.IMWRITE_PNG_COMPRESSION, 1, cv2.IMWRITE_PNG_STRATEGY, cv2.IMWRITE_PNG_STRATEGY_RLE,
              cv2.IMWRITE_PNG_FILTER, cv2.IMWRITE_PNG_FILTER_UP]
DEPTH_PARAMS = [cv2.IMWRITE_PNG_COMPRESSION, 1, cv2.IMWRITE_PNG_STRATEGY, cv2.IMWRITE_PNG_STRATEGY_RLE,
                cv2.IMWRITE_PNG_FILTER, cv2.IMWRITE_PNG_FILTER_NONE]


def encode_rgb(rgb: np.ndarray) -> bytes:
    """uint8 H×W×3 RGB → PNG bytes (stored BGR-on-disk as OpenCV/EuRoC tools expect to read it back)."""
    if rgb.dtype != np.uint8 or rgb.ndim != 3 or rgb.shape[2] != 3:
        raise DatasetError(f"encode_rgb: expected uint8 H×W×3, got {rgb.dtype} {list(rgb.shape)}")
    ok, buffer = cv2.imencode(".png", cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR), RGB_PARAMS)
    if not ok:
        raise DatasetError("encode_rgb: OpenCV failed to encode a PNG")
    return buffer.tobytes()


def encode_depth(depth: np.ndarray) -> bytes:
    """uint16 H×W depth → 16-bit single-channel PNG bytes."""
    if depth.dtype != np.uint16 or depth.ndim != 2:
        raise DatasetError(f"encode_depth: expected uint16 H×W, got {depth.dtype} {list(depth.shape)}")
    ok, buffer = cv2.imencode(".png", depth, DEPTH_PARAMS)
    if not ok:
        raise DatasetError("encode_depth: OpenCV failed to encode a PNG")
    return buffer.tobytes()


class EncoderPool:
    """A bounded thread pool: `submit(fn, *args)` blocks when `max_pending` jobs are in flight, and
    re-raises the first worker error on the next submit or on `drain()`."""

    def __init__(self, workers: int = 2, max_pending: int | None = None) -> None:
        self._pool = ThreadPoolExecutor(max_workers=max(1, workers), thread_name_prefix="png")
        self._pending: list[Future] = []
        self._max = max_pending or 4 * max(1, workers)

    def submit(self, fn, *args) -> None:
        self._pending.append(self._pool.submit(fn, *args))
        while len(self._pending) > self._max:
            self._pending.pop(0).result()
        done = [f for f in self._pending if f.done()]
        for f in done:
            self._pending.remove(f)
            f.result()

    def drain(self) -> None:
        try:
            while self._pending:
                self._pending.pop(0).result()
        finally:
            self._pending.clear()

    def close(self) -> None:
        for f in self._pending:
            f.cancel()
        self._pending.clear()
        self._pool.shutdown(wait=True, cancel_futures=True)
