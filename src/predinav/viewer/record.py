"""Recording what the viewer shows: an animated GIF (Pillow) or an MP4 (ffmpeg, where it exists)."""

from __future__ import annotations

import io
import shutil
import struct
import subprocess
from pathlib import Path

import numpy as np

from predinav.errors import DependencyMissing, PredinavError
from predinav.viewer._deps import require_pillow

RECORD_SUFFIXES = (".gif", ".mp4")


class Recorder:
    """Writes frames (H, W, 3) uint8 to ``path`` at ``fps`` frames per second, as they come.

    A GIF frame is reduced to 256 colours (Pillow, no dithering: the panels are flat colours) and
    appended to the file at once, so memory does not grow with the length of the recording; an
    MP4 is streamed to ffmpeg.
    """

    def __init__(self, path: str | Path, fps: float = 25.0) -> None:
        self.path = Path(path)
        suffix = self.path.suffix.lower()
        if suffix not in RECORD_SUFFIXES:
            raise PredinavError(
                f"cannot record to {self.path}: the file must end in .gif or .mp4, not "
                f"{suffix or 'nothing'!r}"
            )
        if not fps > 0:
            raise PredinavError(f"the recording's fps must be > 0, got {fps}")
        if not self.path.parent.is_dir():
            raise PredinavError(f"cannot record to {self.path}: no folder {self.path.parent}")
        self.fps = float(fps)
        self.kind = suffix[1:]
        self.frames = 0
        self._gif: _GifStream | None = None
        self._ffmpeg: subprocess.Popen | None = None
        self._size: tuple[int, int] | None = None
        self._Image = require_pillow() if self.kind == "gif" else None
        if self.kind == "mp4" and shutil.which("ffmpeg") is None:
            raise DependencyMissing(
                f"recording {self.path} needs ffmpeg on the PATH, which is not there; "
                "record a .gif instead"
            )

    def add(self, frame: np.ndarray) -> None:
        """Append one frame (H, W, 3) uint8; every frame must have the first one's size."""
        frame = np.ascontiguousarray(frame, dtype=np.uint8)
        if frame.ndim != 3 or frame.shape[2] != 3:
            raise PredinavError(f"a recorded frame must be (H, W, 3), got {frame.shape}")
        size = (frame.shape[1], frame.shape[0])
        if self._size is None:
            self._size = size
        elif size != self._size:
            raise PredinavError(f"frame size {size} differs from the first frame's {self._size}")
        if self.kind == "gif":
            image = self._Image.fromarray(frame, "RGB").quantize(
                colors=256, method=self._Image.Quantize.FASTOCTREE, dither=self._Image.Dither.NONE
            )
            if self._gif is None:
                self._gif = _GifStream(self.path, size, self.fps)
            self._gif.add(image)
        else:
            if self._ffmpeg is None:
                self._ffmpeg = _start_ffmpeg(self.path, size, self.fps)
            assert self._ffmpeg.stdin is not None
            self._ffmpeg.stdin.write(frame.tobytes())
        self.frames += 1

    def close(self) -> Path:
        """Write (or finish) the file; returns its path. A recording with no frame is an error."""
        if self.frames == 0:
            raise PredinavError(f"nothing was recorded to {self.path}: no frame was shown")
        if self.kind == "gif":
            assert self._gif is not None
            self._gif.close()
        else:
            assert self._ffmpeg is not None and self._ffmpeg.stdin is not None
            self._ffmpeg.stdin.close()
            if self._ffmpeg.wait() != 0:
                raise PredinavError(f"ffmpeg failed to write {self.path}")
        return self.path


def _start_ffmpeg(path: Path, size: tuple[int, int], fps: float) -> subprocess.Popen:
    w, h = size
    cmd = [
        "ffmpeg",
        "-loglevel",
        "error",
        "-y",
        "-f",
        "rawvideo",
        "-pix_fmt",
        "rgb24",
        "-s",
        f"{w}x{h}",
        "-r",
        f"{fps:g}",
        "-i",
        "-",
        "-vf",
        "pad=ceil(iw/2)*2:ceil(ih/2)*2",
        "-pix_fmt",
        "yuv420p",
        "-c:v",
        "libx264",
        str(path),
    ]
    return subprocess.Popen(cmd, stdin=subprocess.PIPE)


class _GifStream:
    """An animated GIF written frame by frame (GIF89a, looping).

    Each frame is encoded by Pillow as a one-frame GIF; its image block (descriptor, colour
    table, LZW data) is copied into the stream behind a graphic control extension carrying the
    frame's duration. Pillow's own multi-frame writer keeps every frame in memory until the end.
    """

    def __init__(self, path: Path, size: tuple[int, int], fps: float) -> None:
        self.delay = max(2, int(round(100.0 / fps)))  # hundredths of a second
        self.fh = path.open("wb")
        w, h = size
        self.fh.write(b"GIF89a" + struct.pack("<HHBBB", w, h, 0, 0, 0))
        self.fh.write(b"!\xff\x0bNETSCAPE2.0\x03\x01\x00\x00\x00")  # loop for ever

    def add(self, image) -> None:
        buf = io.BytesIO()
        image.save(buf, format="GIF", optimize=False)
        self.fh.write(b"!\xf9\x04\x00" + struct.pack("<H", self.delay) + b"\x00\x00")
        self.fh.write(_image_block(buf.getvalue()))

    def close(self) -> None:
        self.fh.write(b";")
        self.fh.close()


def _skip_sub_blocks(data: bytes, pos: int) -> int:
    while data[pos]:
        pos += data[pos] + 1
    return pos + 1


def _image_block(gif: bytes) -> bytes:
    """The first image of a GIF file, with its colour table made local: the bytes from its image
    descriptor to the end of its LZW data."""
    if gif[:6] not in (b"GIF87a", b"GIF89a"):
        raise PredinavError("Pillow did not write a GIF frame")
    packed = gif[10]
    pos = 13
    table = b""
    if packed & 0x80:
        n = 3 * 2 ** ((packed & 0x07) + 1)
        table, pos = gif[pos : pos + n], pos + n
    while gif[pos] == 0x21:  # extensions: skipped (the stream writes its own)
        pos = _skip_sub_blocks(gif, pos + 2)
    if gif[pos] != 0x2C:
        raise PredinavError("unexpected block in Pillow's GIF frame")
    desc = bytearray(gif[pos : pos + 10])
    pos += 10
    if desc[9] & 0x80:  # a local table already
        n = 3 * 2 ** ((desc[9] & 0x07) + 1)
        table, pos = gif[pos : pos + n], pos + n
    elif table:
        desc[9] = (desc[9] & 0x40) | 0x80 | (packed & 0x07)
    start = pos
    end = _skip_sub_blocks(gif, pos + 1)  # the LZW minimum code size, then the data
    return bytes(desc) + table + gif[start:end]
