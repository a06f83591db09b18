"""The simulated wrist camera: a device's coloured labels as the real camera would see them.

Ground truth of the scene: each device carries flat coloured labels on its
front panel (:data:`DEVICES`, positions in mm in the device's frame). The
camera looks down on the labels' plane from the viewing height; the device
sits at a displacement ``(dx, dy)`` mm and rotation ``rot`` degrees in the
plane frame (origin where the optical axis meets the plane, x right, y up the
picture, counter-clockwise), the same frame and sense in which the vision
reports a displacement. Zero displacement is where the device's model was trained.

What the picture goes through, each figure from ``[sim.camera]``
(:mod:`labbot_core.sim.parameters`):

- optics: pinhole with the true principal point, radial distortion ``k1``
  and a small tilt of the optical axis that no calibration removes (the
  perspective the paper's 2-D model leaves), Gaussian blur;
- illumination: one of four levels (figure 11: overexposed, normal, dark,
  very dark) times a vignetting falloff towards the corners;
- sensor: shot noise and read noise per channel, clipping at 255 (an
  overexposed picture loses saturation where a channel clips), a residual
  white-balance error;
- the chroma path: CCIR-601 U and V blurred horizontally (less bandwidth) and
  given noise of their own, then decoded to 8-bit BGR.

Limits: the labels are flat and coplanar (no parallax between them), the
light has no direction (no shadows, no specular highlights), there is no
motion blur, no interlace, no compression. The panel around the labels is a
textured grey with dark details; outside it the lab bench is a darker grey.
"""

from __future__ import annotations

import math
import threading
import zlib
from collections import OrderedDict
from dataclasses import dataclass, field, replace
from types import EllipsisType
from typing import Any, NamedTuple

import cv2
import numpy as np

from labbot_core.events import EventBus
from labbot_core.hw.camera import Camera
from labbot_core.timing import Clock, Future

__all__ = [
    "DEVICES",
    "LIGHT_LEVELS",
    "PIGMENTS",
    "Displacement",
    "Label",
    "Renderer",
    "Scene",
    "SimCamera",
    "SimCameraParams",
    "Target",
    "marker_target",
    "renderer_for",
]

#: illumination levels of the paper's figure 11, darkest last
LIGHT_LEVELS = ("overexposed", "normal", "dark", "very_dark")

#: linear reflectance (R, G, B) of the label pigments
PIGMENTS: dict[str, tuple[float, float, float]] = {
    "red": (0.75, 0.12, 0.10),
    "yellow": (0.70, 0.75, 0.10),
    "green": (0.12, 0.55, 0.20),
    "blue": (0.10, 0.30, 0.75),
    "magenta": (0.70, 0.15, 0.70),
    "orange": (0.80, 0.40, 0.08),     # used by no device: for unknown scenes
}
_HOUSING = (0.62, 0.62, 0.60)     # device front panel
_BENCH = (0.33, 0.33, 0.35)       # around the panel
_DARK = (0.08, 0.08, 0.08)        # details: screws, slots, print
_WHITE = (0.85, 0.85, 0.85)       # ArUco marker's white, stickers
_TEXEL = 0.1                      # mm per texel of the scene texture
_HALF_W, _HALF_H = 95.0, 80.0     # texture extent (mm from the device origin)
_PANEL_W, _PANEL_H = 80.0, 66.0   # panel half-extent (mm)


@dataclass(frozen=True)
class Label:
    """A flat coloured label: pigment, centre (mm, device frame), size (mm), shape."""

    pigment: str
    x: float
    y: float
    w: float = 11.0
    h: float = 11.0
    shape: str = "rect"       # "rect" or "disc" (diameter w)
    angle: float = 0.0        # degrees, counter-clockwise


@dataclass(frozen=True)
class Target:
    """What the camera looks at: labels (or an ArUco marker) on a device's panel."""

    name: str
    labels: tuple[Label, ...] = ()
    marker: int | None = None          # ArUco id in DICT_4X4_50
    marker_size: float = 30.0          # mm, black border included
    marker_xy: tuple[float, float] = (0.0, 0.0)
    details: bool = True               # screws, slots and print on the panel


def _t(name: str, *labels: Label) -> Target:
    return Target(name, tuple(labels))


#: the seven devices' labels (mm, device frame: x right, y up as the camera sees it)
DEVICES: dict[str, Target] = {t.name: t for t in (
    _t("sampler", Label("red", -20, 10), Label("blue", 18, 12, shape="disc"),
       Label("yellow", -4, -12, 14, 9), Label("green", 22, -10)),
    _t("pipette", Label("blue", -22, -8, 9, 14), Label("blue", 2, 13), Label("red", 21, -5,
       shape="disc"), Label("magenta", 6, -13, 12, 8)),
    _t("centrifuge", Label("blue", -18, 8, 12, 12), Label("yellow", 0, -11, shape="disc"),
       Label("red", 20, 7, 10, 13), Label("yellow", -24, -13, 9, 9)),
    _t("cedex", Label("green", -22, -5, shape="disc"), Label("magenta", -4, 12, 13, 9),
       Label("yellow", 15, -12), Label("red", 24, 11, 9, 9), Label("blue", -7, -13, 9, 9)),
    _t("fridge", Label("magenta", -22, 12), Label("green", 20, 12, 13, 9),
       Label("blue", -13, -12, shape="disc"), Label("magenta", 14, -8, 9, 12)),
    _t("scanner", Label("yellow", -24, 0, 9, 14), Label("red", -1, 12), Label("green", 4, -12,
       shape="disc"), Label("blue", 24, 3)),
    _t("storage", Label("red", -24, -12), Label("green", -9, 10, 12, 9),
       Label("yellow", 10, 13, shape="disc"), Label("magenta", 25, -6, 9, 12),
       Label("blue", 5, -10, 9, 9)),
)}


def marker_target(device: str, marker_id: int = 7, size: float = 30.0) -> Target:
    """The peer's scene: ``device``'s panel with one ArUco marker instead of its labels."""
    base = DEVICES[device]
    return replace(base, name=f"{device}-aruco", labels=(), marker=marker_id,
                   marker_size=size)


class Displacement(NamedTuple):
    """Where the device is relative to its trained position (plane frame)."""

    dx_mm: float = 0.0
    dy_mm: float = 0.0
    rot_deg: float = 0.0


@dataclass(frozen=True)
class Scene:
    """What the simulated camera sees: a target, its displacement, the light."""

    target: Target | None = None
    displacement: Displacement = field(default_factory=Displacement)
    light: str | float = "normal"


@dataclass(frozen=True)
class SimCameraParams:
    """The ``[sim.camera]`` figures in program units (mm, px, radians, DN)."""

    width: int = 768
    height: int = 576
    viewing_height_mm: float = 140.0
    field_width_mm: float = 105.0
    principal: tuple[float, float] = (386.0, 286.0)
    k1: float = -0.06
    tilt: tuple[float, float] = (math.radians(1.2), math.radians(-0.8))
    blur_px: float = 0.7
    white_level: float = 200.0
    vignetting: float = 0.25
    read_noise: float = 1.5
    shot_noise: float = 0.02
    chroma_noise: float = 1.5
    chroma_blur_px: float = 1.2
    white_balance: tuple[float, float, float] = (1.02, 1.0, 0.98)
    #: illumination of each of :data:`LIGHT_LEVELS`, relative to normal
    lights: tuple[float, float, float, float] = (2.4, 1.0, 0.3, 0.1)

    @classmethod
    def from_config(cls, config: Any = None) -> SimCameraParams:
        """The figures of a configuration's ``[sim.camera]`` (default: the defaults)."""
        if config is None:
            from labbot_core.config import load_config

            config = load_config()
        s = config.section("sim.camera")
        return cls(
            width=int(config["camera.width"]), height=int(config["camera.height"]),
            viewing_height_mm=1000.0 * s["viewing_height"],
            field_width_mm=1000.0 * s["field_width"],
            principal=(float(s["principal_x"]), float(s["principal_y"])), k1=float(s["k1"]),
            tilt=(float(s["tilt_x"]), float(s["tilt_y"])), blur_px=float(s["blur"]),
            white_level=float(s["white_level"]), vignetting=float(s["vignetting"]),
            read_noise=float(s["read_noise"]), shot_noise=float(s["shot_noise"]),
            chroma_noise=float(s["chroma_noise"]), chroma_blur_px=float(s["chroma_blur"]),
            white_balance=tuple(float(g) for g in s["white_balance"]),  # type: ignore[arg-type]
            lights=tuple(float(s[f"light_{name}"]) for name in LIGHT_LEVELS))  # type: ignore[arg-type]

    @property
    def focal_px(self) -> float:
        """Focal length (square pixels) that gives ``field_width_mm`` at the viewing height."""
        return (self.width / 2.0) / (self.field_width_mm / 2.0 / self.viewing_height_mm)

    def light_factor(self, light: str | float) -> float:
        if isinstance(light, int | float) and not isinstance(light, bool):
            if not light > 0:
                raise ValueError(f"light factor must be above 0, got {light}")
            return float(light)
        key = str(light).replace("-", "_").replace(" ", "_")
        if key not in LIGHT_LEVELS:
            raise ValueError(f"unknown light level {light!r} (known: {', '.join(LIGHT_LEVELS)})")
        return self.lights[LIGHT_LEVELS.index(key)]


def _gauss_kernel_1d(sigma: float) -> np.ndarray:
    r = max(1, math.ceil(3.0 * sigma))
    x = np.arange(-r, r + 1, dtype=np.float64)
    k = np.exp(-0.5 * (x / sigma) ** 2)
    return (k / k.sum()).astype(np.float32)


def _draw_texture(target: Target, blur_texels: float) -> np.ndarray:
    """The target's reflectance (BGR, float32) on a grid of ``_TEXEL`` mm, pre-blurred.

    Texel ``(row, col)`` has its centre at ``x = (col + 0.5) * _TEXEL - _HALF_W``,
    ``y = _HALF_H - (row + 0.5) * _TEXEL``. Shapes are drawn anti-aliased with
    sub-texel precision and painted over their bounding boxes only.
    """
    w = round(2 * _HALF_W / _TEXEL)
    h = round(2 * _HALF_H / _TEXEL)
    shift = 4
    one = 1 << shift
    # the bench, and the panel with a slow shading across it
    cols = np.arange(w, dtype=np.float32)
    rows = np.arange(h, dtype=np.float32)
    shade = 1.0 + 0.04 * np.outer(np.cos(rows * (2 * math.pi / (h * 1.7)) + 0.3),
                                  np.sin(cols * (2 * math.pi / (w * 1.3)) + 0.7))
    tex = shade[..., None] * np.array(_HOUSING[::-1], np.float32)
    inside_x = np.abs((cols + 0.5) * _TEXEL - _HALF_W) <= _PANEL_W
    inside_y = np.abs(_HALF_H - (rows + 0.5) * _TEXEL) <= _PANEL_H
    tex[~(inside_y[:, None] & inside_x[None, :])] = _BENCH[::-1]
    tex = tex.astype(np.float32)

    def to_tex(x: float, y: float) -> tuple[float, float]:
        return (x + _HALF_W) / _TEXEL - 0.5, (_HALF_H - y) / _TEXEL - 0.5

    def paint_poly(pts_mm: np.ndarray, colour: tuple[float, float, float]) -> None:
        pts = np.array([to_tex(float(x), float(y)) for x, y in pts_mm])
        x0, y0 = np.floor(pts.min(axis=0)).astype(int) - 2
        x1, y1 = np.ceil(pts.max(axis=0)).astype(int) + 3
        m = np.zeros((y1 - y0, x1 - x0), np.uint8)
        cv2.fillPoly(m, [np.round((pts - (x0, y0)) * one).astype(np.int32)], 255, cv2.LINE_AA,
                     shift)
        blend(m, x0, y0, colour)

    def paint_disc(x: float, y: float, radius_mm: float,
                   colour: tuple[float, float, float]) -> None:
        cx, cy = to_tex(x, y)
        r = radius_mm / _TEXEL
        x0, y0 = math.floor(cx - r) - 2, math.floor(cy - r) - 2
        size = math.ceil(2 * r) + 5
        m = np.zeros((size, size), np.uint8)
        cv2.circle(m, (round((cx - x0) * one), round((cy - y0) * one)), round(r * one), 255, -1,
                   cv2.LINE_AA, shift)
        blend(m, x0, y0, colour)

    def blend(m: np.ndarray, x0: int, y0: int, colour: tuple[float, float, float]) -> None:
        # clip the box to the texture
        ys, xs = slice(max(y0, 0), min(y0 + m.shape[0], h)), slice(max(x0, 0),
                                                                    min(x0 + m.shape[1], w))
        m = m[ys.start - y0:ys.stop - y0, xs.start - x0:xs.stop - x0]
        a = m.astype(np.float32)[..., None] * np.float32(1.0 / 255.0)
        roi = tex[ys, xs]
        roi[:] = roi * (1.0 - a) + np.array(colour[::-1], np.float32) * a

    def rect(cx: float, cy: float, rw: float, rh: float, ang: float) -> np.ndarray:
        c, s = math.cos(math.radians(ang)), math.sin(math.radians(ang))
        pts = np.array([[-rw / 2, -rh / 2], [rw / 2, -rh / 2], [rw / 2, rh / 2], [-rw / 2, rh / 2]])
        return np.column_stack([cx + c * pts[:, 0] - s * pts[:, 1],
                                cy + s * pts[:, 0] + c * pts[:, 1]])

    if target.details:
        rng = np.random.default_rng(zlib.crc32(target.name.split("-")[0].encode()))
        for _ in range(6):  # screws near the panel's edges
            x = float(rng.uniform(-_PANEL_W + 4, _PANEL_W - 4))
            y = float(rng.choice([-1, 1]) * rng.uniform(_PANEL_H - 12, _PANEL_H - 4))
            paint_disc(x, y, 1.6, _DARK)
        for _ in range(2):  # slots and print lines outside the labels' area
            x = float(rng.uniform(-50, 50))
            y = float(rng.choice([-1, 1]) * rng.uniform(26, 40))
            paint_poly(rect(x, y, float(rng.uniform(15, 40)), float(rng.uniform(1.0, 3.0)),
                            float(rng.uniform(-5, 5))), _DARK)
    for lab in target.labels:
        colour = PIGMENTS[lab.pigment]
        if lab.shape == "disc":
            paint_disc(lab.x, lab.y, lab.w / 2, colour)
        else:
            paint_poly(rect(lab.x, lab.y, lab.w, lab.h, lab.angle), colour)
    if target.marker is not None:
        _draw_marker(tex, target)
    if blur_texels > 0:
        k = _gauss_kernel_1d(blur_texels)
        tex = cv2.sepFilter2D(tex, -1, k, k, borderType=cv2.BORDER_REPLICATE)
    return tex


def _draw_marker(tex: np.ndarray, target: Target) -> None:
    """An ArUco marker (DICT_4X4_50) with a one-module white quiet zone."""
    assert target.marker is not None
    dictionary = cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_4X4_50)
    cells = 6  # 4 x 4 bits and the black border
    side_tex = round(target.marker_size / _TEXEL)
    code = cv2.aruco.generateImageMarker(dictionary, target.marker, cells)  # one pixel a cell
    quiet = np.full((cells + 2, cells + 2), 255, np.uint8)
    quiet[1:-1, 1:-1] = code
    module = side_tex / cells
    big = cv2.resize(quiet, (round(module * (cells + 2)),) * 2, interpolation=cv2.INTER_NEAREST)
    mx, my = target.marker_xy
    half = module * (cells + 2) / 2 * _TEXEL
    c0 = round((mx - half + _HALF_W) / _TEXEL)   # first texel right of the left edge
    r0 = round((_HALF_H - (my + half)) / _TEXEL)
    sub = tex[r0:r0 + big.shape[0], c0:c0 + big.shape[1]]
    white = np.array(_WHITE[::-1], np.float32)
    black = np.array(_DARK[::-1], np.float32)
    on = (big[: sub.shape[0], : sub.shape[1]] > 127)[..., None]
    sub[:] = np.where(on, white, black)


#: CCIR-601 encoding of (B, G, R) into (Y, U, V) without offsets, and its inverse
_ENCODE = np.array([[0.114, 0.587, 0.299],
                    [0.492 * 0.886, -0.492 * 0.587, -0.492 * 0.299],
                    [-0.877 * 0.114, -0.877 * 0.587, 0.877 * 0.701]], np.float32)
_DECODE = np.linalg.inv(_ENCODE.astype(np.float64)).astype(np.float32)


class Renderer:
    """Renders targets through the simulated optics, light, sensor and chroma path."""

    def __init__(self, params: SimCameraParams) -> None:
        self.params = p = params
        f = p.focal_px
        k = np.array([[f, 0.0, p.principal[0]], [0.0, f, p.principal[1]], [0.0, 0.0, 1.0]])
        dist = np.array([p.k1, 0.0, 0.0, 0.0, 0.0])
        ys, xs = np.mgrid[0:p.height, 0:p.width].astype(np.float64)
        pix = np.stack([xs.ravel(), ys.ravel()], axis=1).reshape(-1, 1, 2)
        norm = cv2.undistortPoints(pix, k, dist).reshape(-1, 2)
        rays = np.column_stack([norm, np.ones(len(norm))])
        tx, ty = p.tilt
        rx = np.array([[1, 0, 0], [0, math.cos(tx), -math.sin(tx)], [0, math.sin(tx),
                                                                      math.cos(tx)]])
        ry = np.array([[math.cos(ty), 0, math.sin(ty)], [0, 1, 0], [-math.sin(ty), 0,
                                                                    math.cos(ty)]])
        base = np.array([[1.0, 0, 0], [0, -1.0, 0], [0, 0, -1.0]])  # camera axes in the plane
        d = rays @ (base @ rx @ ry).T
        t = p.viewing_height_mm / -d[:, 2]
        # the plane frame's origin is where the optical axis meets the plane, as in the
        # vision's calibration (a rotation of the device turns about that point)
        axis = (base @ rx @ ry) @ np.array([0.0, 0.0, 1.0])
        origin = axis[:2] * (p.viewing_height_mm / -axis[2])
        #: plane coordinates (mm) seen by every pixel
        self.plane_x = (t * d[:, 0] - origin[0]).reshape(p.height, p.width).astype(np.float32)
        self.plane_y = (t * d[:, 1] - origin[1]).reshape(p.height, p.width).astype(np.float32)
        r2 = ((xs - (p.width - 1) / 2) ** 2 + (ys - (p.height - 1) / 2) ** 2)
        r2 /= r2.max()
        self.vignette = (1.0 - p.vignetting * r2).astype(np.float32)
        mm_per_px = p.viewing_height_mm / f
        # blur of the texture: optics, plus the box of one pixel (variance 1/12)
        self.blur_texels = math.sqrt(p.blur_px ** 2 + 1.0 / 12.0) * mm_per_px / _TEXEL
        self._textures: OrderedDict[Target, np.ndarray] = OrderedDict()
        self._lock = threading.Lock()
        self._chroma_kernel = (_gauss_kernel_1d(p.chroma_blur_px) if p.chroma_blur_px > 0
                               else None)

    def texture(self, target: Target) -> np.ndarray:
        # renderers are shared and cameras render on worker threads in real time
        with self._lock:
            tex = self._textures.get(target)
            if tex is None:
                tex = _draw_texture(target, self.blur_texels)
                self._textures[target] = tex
                while len(self._textures) > 9:
                    self._textures.popitem(last=False)
            else:
                self._textures.move_to_end(target)
            return tex

    def reflectance(self, target: Target | None, d: Displacement) -> np.ndarray:
        """Reflectance (BGR, float32) every pixel sees, before light and noise."""
        if target is None:
            target = Target("empty", details=False)
        c, s = math.cos(math.radians(d.rot_deg)), math.sin(math.radians(d.rot_deg))
        x = self.plane_x - np.float32(d.dx_mm)
        y = self.plane_y - np.float32(d.dy_mm)
        col = (c * x + s * y) * np.float32(1.0 / _TEXEL) + np.float32(_HALF_W / _TEXEL - 0.5)
        row = np.float32(_HALF_H / _TEXEL - 0.5) - (-s * x + c * y) * np.float32(1.0 / _TEXEL)
        return cv2.remap(self.texture(target), col, row, cv2.INTER_LINEAR,
                         borderMode=cv2.BORDER_CONSTANT, borderValue=_BENCH[::-1])

    def render(self, scene: Scene, rng: np.random.Generator) -> np.ndarray:
        """One 8-bit BGR picture of ``scene``."""
        p = self.params
        refl = self.reflectance(scene.target, scene.displacement)
        gain = np.array(p.white_balance[::-1], np.float32) * np.float32(
            p.white_level * p.light_factor(scene.light))
        signal = refl * gain * self.vignette[..., None]
        sigma = np.sqrt(np.float32(p.read_noise ** 2) + np.float32(p.shot_noise) * signal)
        signal += sigma * rng.standard_normal(signal.shape, dtype=np.float32)
        np.clip(signal, 0.0, 255.0, out=signal)
        yuv = cv2.transform(signal, _ENCODE)
        uv = np.ascontiguousarray(yuv[..., 1:])
        noise = rng.standard_normal(uv.shape, dtype=np.float32)
        k = self._chroma_kernel
        if k is not None:
            one = np.ones(1, np.float32)
            uv = cv2.sepFilter2D(uv, -1, k, one, borderType=cv2.BORDER_REPLICATE)
            noise = cv2.sepFilter2D(noise, -1, k, one, borderType=cv2.BORDER_REPLICATE)
            noise *= np.float32(1.0 / math.sqrt(float((k * k).sum())))
        uv += np.float32(p.chroma_noise) * noise
        yuv[..., 1:] = uv
        out = cv2.transform(yuv, _DECODE)
        # saturating, rounding conversion to 8 bits (negative values first to zero)
        return cv2.convertScaleAbs(cv2.max(out, 0.0))


_RENDERERS: dict[SimCameraParams, Renderer] = {}


def renderer_for(params: SimCameraParams) -> Renderer:
    """A shared renderer per set of figures (its per-pixel rays are computed once)."""
    key = params
    r = _RENDERERS.get(key)
    if r is None:
        r = _RENDERERS[key] = Renderer(params)
    return r


class SimCamera(Camera):
    """The simulated wrist camera: renders the scene set with :meth:`set_scene`.

    ``device`` is a device name of :data:`DEVICES`, a :class:`Target`, or
    ``None`` (an empty panel). The caller may give the displacement at
    capture time (``capture(displacement=...)``), e.g. the platform's residual
    docking error transformed into the camera's plane frame.
    """

    def __init__(self, clock: Clock, device: str | Target | None, params: SimCameraParams,
                 rng: np.random.Generator, *, name: str = "wrist",
                 events: EventBus | None = None, light: str | float = "normal") -> None:
        super().__init__(name, clock, params.width, params.height, events)
        self.params = params
        self.rng = rng
        #: a fault: every frame black (see labbot_core.sim.faults)
        self.black = False
        self.renderer = renderer_for(params)
        self.scene = Scene(self._target(device), Displacement(), light)
        params.light_factor(light)

    @staticmethod
    def _target(device: str | Target | None) -> Target | None:
        if device is None or isinstance(device, Target):
            return device
        if device not in DEVICES:
            raise ValueError(f"unknown simulated device '{device}' (known: "
                             f"{', '.join(DEVICES)})")
        return DEVICES[device]

    def set_scene(self, *, device: str | Target | EllipsisType | None = ...,
                  dx_mm: float | None = None, dy_mm: float | None = None,
                  rot_deg: float | None = None, light: str | float | None = None) -> Scene:
        """Change what the camera sees; arguments left out keep their value."""
        s = self.scene
        d = s.displacement
        target = s.target if isinstance(device, EllipsisType) else self._target(device)
        disp = Displacement(d.dx_mm if dx_mm is None else float(dx_mm),
                            d.dy_mm if dy_mm is None else float(dy_mm),
                            d.rot_deg if rot_deg is None else float(rot_deg))
        if light is not None:
            self.params.light_factor(light)
        self.scene = Scene(target, disp, s.light if light is None else light)
        return self.scene

    def capture(self, displacement: Displacement | tuple[float, float, float] | None = None
                ) -> np.ndarray:
        """A picture of the scene; ``displacement`` (mm, mm, deg) overrides the scene's."""
        return self._accept(self._render(self._scene_at(displacement), self.black))

    def grab(self, displacement: Displacement | tuple[float, float, float] | None = None
             ) -> Future[np.ndarray]:
        """:meth:`capture` as a future, rendered off the clock's thread in real time.

        The scene is taken now; the world may move on while the picture renders.
        """
        scene, black = self._scene_at(displacement), self.black
        return self._grab(lambda: self._render(scene, black))

    def _scene_at(self, displacement: Displacement | tuple[float, float, float] | None
                  ) -> Scene:
        """The scene, with ``displacement`` (mm, mm, deg) instead of its own if given."""
        if displacement is None:
            return self.scene
        return replace(self.scene, displacement=Displacement(*map(float, displacement)))

    def _capture(self) -> np.ndarray:
        return self._render(self.scene, self.black)

    def _render(self, scene: Scene, black: bool) -> np.ndarray:
        if black:  # a fault: the lens covered, the sensor dead
            return np.zeros((self.height, self.width, 3), np.uint8)
        return self.renderer.render(scene, self.rng)
