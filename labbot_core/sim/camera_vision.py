"""``confirmmodel``, ``centermodel``, ``centerregion`` through the wrist camera and vision.

The camera looks along the tool's z axis (its frame is the tool's: image x
is the tool's x, image "up" is the tool's -y). A device's labels lie in its
taught frame's xy plane; the model was trained from ``DEV @ CAMERA_VIEW``.
With the tool at ``X`` and the device truly at ``D`` (the workcell's true
frame), the labels are displaced from their taught place in the camera
frame by ``Delta = X^-1 @ D @ CAMERA_VIEW`` (identity when the tool is at the
taught view of the device where it truly is). The simulated camera renders
the labels with that in-plane displacement (mm, image axes, rotation
counter-clockwise in the picture), the vision system measures it from the
picture, and the measurement becomes the tool-frame correction the scripts'
centring loops apply: ``d = (dx, -dy, 0, 0, 0, -rot)``.

The light level and the camera's noise are the simulated camera's
(``[sim.camera]``); what the vision system does not find is an error of the
script line (a model not confirmed, no region of that colour).
"""

from __future__ import annotations

import math

import numpy as np

from labbot_core.boundedlog import BoundedLog
from labbot_core.hw.arm import Arm, Transform
from labbot_core.script.operations import ModelNotConfirmed, VisionError
from labbot_core.sim.camera import SimCamera
from labbot_core.sim.workcell import Workcell
from labbot_core.timing import Scheduler
from labbot_core.vision import VisionSystem
from labbot_core.vision.errors import VisionError as PipelineError

__all__ = ["CameraVision"]


class CameraVision:
    """Implements :class:`~labbot_core.script.operations.VisionOps` with real pictures."""

    def __init__(self, clock: Scheduler, camera: SimCamera, vision: VisionSystem, arm: Arm,
                 workcell: Workcell, frame_time: float = 0.04) -> None:
        self.clock = clock
        self.camera = camera
        self.vision = vision
        self.arm = arm
        self.workcell = workcell
        self.frame_time = frame_time
        #: (clock time, request, device, true displacement, measured) of every look
        self.record: BoundedLog[tuple[float, str, str, tuple[float, float, float],
                                      tuple[float, float, float]]] = BoundedLog(10_000)

    def true_displacement(self, device: str) -> tuple[float, float, float]:
        """The labels' displacement in the picture: (mm, mm, degrees counter-clockwise)."""
        x = self.arm.pose()
        d = self.workcell.device_frame(device)
        delta = x.inverse() @ d @ self.workcell.taught["CAMERA_VIEW"]
        px, py, _ = (float(v) for v in delta.position)
        rz = math.atan2(float(delta.rotation[1, 0]), float(delta.rotation[0, 0]))
        return px * 1e3, -py * 1e3, -math.degrees(rz)

    async def _picture(self, device: str) -> np.ndarray:
        docked = self.workcell.docked
        await self.clock.sleep(self.frame_time)
        if docked is None or docked not in self.vision.models:
            self.camera.set_scene(device=None)
            return await self.camera.grab()
        self.camera.set_scene(device=docked)
        return await self.camera.grab(displacement=self.true_displacement(docked))

    @staticmethod
    def _correction(dx_mm: float, dy_mm: float, rot_deg: float) -> Transform:
        return Transform.from_coords(dx_mm * 1e-3, -dy_mm * 1e-3, 0.0, 0.0, 0.0,
                                     -math.radians(rot_deg))

    async def _model(self, request: str, device: str, confirm: bool) -> Transform:
        image = await self._picture(device)
        try:
            r = self.vision.confirm(image, device) if confirm else \
                self.vision.locate(image, device)
        except PipelineError as exc:
            raise ModelNotConfirmed(f"{request} {device}: {exc}") from None
        truth = self.true_displacement(self.workcell.docked or device) \
            if self.workcell.docked else (0.0, 0.0, 0.0)
        self.record.append((self.clock.now(), request, device, truth,
                            (r.dx_mm, r.dy_mm, r.rot_deg)))
        return self._correction(r.dx_mm, r.dy_mm, r.rot_deg)

    async def confirm_model(self, device: str) -> Transform:
        return await self._model("confirmmodel", device, True)

    async def model_offset(self, device: str) -> Transform:
        return await self._model("centermodel", device, False)

    async def region_offset(self, colour: str) -> Transform:
        image = await self._picture(self.workcell.docked or "")
        try:
            region = self.vision.centermost_region(image, colour)
        except PipelineError as exc:
            raise VisionError(f"centerregion {colour}: {exc}") from None
        return Transform.from_coords(region.x_mm * 1e-3, -region.y_mm * 1e-3)
