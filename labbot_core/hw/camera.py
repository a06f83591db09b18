"""The camera seam: the colour camera on the arm's wrist (paper section II).

:meth:`Camera.capture` returns one 8-bit BGR picture of ``width`` x
``height`` (768 x 576, a PAL frame); a frame of another shape is refused, so
the vision's calibration always applies. :meth:`Camera.grab` is the same
picture as a future: on a real-time clock the frame is taken on a worker
thread (a framegrabber waits up to a frame period for the next frame; the
simulated camera renders for 40 ms and more), so the drives' cycle and every
other timer go on meanwhile. Implementations: :class:`OpenCVCamera`
(any OpenCV capture source: a framegrabber or V4L2 device, a video file, an
image sequence such as ``frames/%03d.png``) and the simulated camera
(:class:`labbot_core.sim.camera.SimCamera`), picked by ``[camera] impl``.

The ``[camera]`` section also holds the camera's calibration for the viewing
height (focal lengths, principal point, radial distortion), which the vision
uses to turn pixels into millimetres. Its defaults are the calibration of the
simulated wrist camera; a real camera needs its own.
"""

from __future__ import annotations

from abc import abstractmethod
from collections.abc import Callable
from typing import Any

import cv2
import numpy as np

from labbot_core.config.schema import Key, register
from labbot_core.errors import LabBotError
from labbot_core.events import EventBus
from labbot_core.hw.base import Seam
from labbot_core.timing import Clock, Future
from labbot_core.timing.offload import Offload

__all__ = ["CAMERA", "Camera", "CameraError", "OpenCVCamera", "make_camera"]

CAMERA = register("camera", "Wrist colour camera and its calibration at the viewing height.", [
    Key("impl", "sim", "Implementation.", choices=("sim", "opencv"), seam=True),
    Key("source", "0", "OpenCV capture source: a device index, a device path, a video file, "
        "an image sequence (frames/%03d.png) or a stream URL."),
    Key("width", 768, "Frame width.", unit="px", min=16, max=8192),
    Key("height", 576, "Frame height.", unit="px", min=16, max=8192),
    Key("viewing_height", 0.14, "Camera centre above the labels' plane when the arm looks "
        "at a device.", unit="m", min=0.02, max=1.0, source="paper VI: about 14 cm"),
    Key("focal_x", 1024.0, "Calibrated focal length along the rows.", unit="px",
        min=10.0, max=100000.0),
    Key("focal_y", 1024.0, "Calibrated focal length along the columns.", unit="px",
        min=10.0, max=100000.0),
    Key("centre_x", 386.0, "Calibrated principal point, column (pixel centres at integers).",
        unit="px", min=0.0, max=8192.0),
    Key("centre_y", 286.0, "Calibrated principal point, row.", unit="px", min=0.0, max=8192.0),
    Key("k1", -0.06, "Calibrated radial distortion k1 (OpenCV's model).", min=-2.0, max=2.0),
    Key("k2", 0.0, "Calibrated radial distortion k2 (OpenCV's model).", min=-2.0, max=2.0),
])


class CameraError(LabBotError):
    """The camera cannot be opened or delivers no usable frame."""


class Camera(Seam[np.ndarray]):
    """Base of every camera implementation: validated frames, counters, listeners."""

    kind = "camera"

    def __init__(self, name: str, clock: Clock, width: int = 768, height: int = 576,
                 events: EventBus | None = None) -> None:
        super().__init__(name, clock, events)
        self.width = width
        self.height = height
        self._offload = Offload(clock, f"camera-{name}")

    def capture(self) -> np.ndarray:
        """One BGR picture (uint8, ``height`` x ``width`` x 3); :class:`CameraError` if none."""
        return self._accept(self._capture())

    def grab(self) -> Future[np.ndarray]:
        """:meth:`capture` without blocking the clock's thread in real time.

        The future resolves on the clock's thread with the frame, or with
        :class:`CameraError`. On an accelerated clock the frame is taken at once
        (simulated time does not pass while it is made).
        """
        return self._grab(self._capture)

    def _grab(self, take: Callable[[], np.ndarray]) -> Future[np.ndarray]:
        fut: Future[np.ndarray] = Future(self.clock)

        def accept(raw: Future[np.ndarray]) -> None:
            try:
                fut.set_result_if_pending(self._accept(raw.result()))
            except Exception as exc:  # CameraError, or what the device raised: the caller's
                fut.set_exception_if_pending(exc)

        raw = self._offload.run(take)
        if raw.done():          # accelerated: at once
            accept(raw)
        else:
            raw.add_done_callback(accept)
        return fut

    def _accept(self, frame: Any) -> np.ndarray:
        if (not isinstance(frame, np.ndarray) or frame.dtype != np.uint8
                or frame.shape != (self.height, self.width, 3)):
            self.count("bad_frames")
            shape = getattr(frame, "shape", None)
            raise CameraError(f"camera {self.name}: frame of shape {shape} "
                              f"({getattr(frame, 'dtype', type(frame).__name__)}), expected "
                              f"{self.width} x {self.height} BGR uint8")
        self.count("frames")
        self.deliver(frame)
        return frame

    @abstractmethod
    def _capture(self) -> np.ndarray:
        """Grab and return one frame."""

    def open(self) -> None:
        """Acquire the device (implementations that need it)."""

    def close(self) -> None:
        """Release the device (and the worker thread of :meth:`grab`)."""
        self._offload.close()

    def __enter__(self) -> Camera:
        self.open()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class OpenCVCamera(Camera):
    """A camera read through OpenCV's ``VideoCapture`` (framegrabber, V4L2, file, stream)."""

    def __init__(self, name: str, clock: Clock, source: str | int, width: int = 768,
                 height: int = 576, events: EventBus | None = None) -> None:
        super().__init__(name, clock, width, height, events)
        if isinstance(source, str) and source.strip().isdigit():
            source = int(source)
        self.source = source
        self._cap: Any = None

    def open(self) -> None:
        if self._cap is not None:
            return
        cap = cv2.VideoCapture(self.source)
        if not cap.isOpened():
            cap.release()
            self.count("open_errors")
            raise CameraError(f"camera {self.name}: cannot open capture source {self.source!r}")
        if isinstance(self.source, int):  # a device: ask for the frame size
            cap.set(cv2.CAP_PROP_FRAME_WIDTH, self.width)
            cap.set(cv2.CAP_PROP_FRAME_HEIGHT, self.height)
        self._cap = cap

    def close(self) -> None:
        super().close()
        if self._cap is not None:
            self._cap.release()
            self._cap = None

    def _capture(self) -> np.ndarray:
        if self._cap is None:
            self.open()
        ok, frame = self._cap.read()
        if not ok or frame is None:
            self.count("read_errors")
            raise CameraError(f"camera {self.name}: no frame from {self.source!r} (the source "
                              "ended or the device stopped)")
        return frame


def make_camera(config: Any, clock: Clock, *, events: EventBus | None = None,
                rng: np.random.Generator | None = None, name: str = "wrist") -> Camera:
    """The camera ``[camera] impl`` names: ``"opencv"`` or the simulated one (``"sim"``)."""
    s = config.section("camera")
    if s["impl"] == "opencv":
        return OpenCVCamera(name, clock, s["source"], int(s["width"]), int(s["height"]), events)
    from labbot_core.sim.camera import SimCamera, SimCameraParams

    gen = rng if rng is not None else np.random.default_rng(int(config["sim.seed"]))
    return SimCamera(clock, None, SimCameraParams.from_config(config), gen, name=name,
                     events=events)
