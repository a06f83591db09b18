"""The simulated operations a script runs on: arm, gripper, force sensor, platform, vision.

:func:`build_sim_operations` wires the plain simulated seams and stand-ins of
this package into :class:`~labbot_core.script.operations.SeamOperations`,
with every figure from the effective configuration (``[arm]``, ``[script]``
and the ``[sim.*]`` sections). The arm is the simulated PA-10
(:mod:`labbot_core.sim.pa10_arm`); issue 7 swaps in the devices, the real
platform motion and vision.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from labbot_core.config import Config, load_config
from labbot_core.events import EventBus
from labbot_core.hw.arm import ArmSettings
from labbot_core.lab import Inventory, InventorySlots
from labbot_core.planning import LabMap, load_map
from labbot_core.platform.ops import MotionPlatformOps
from labbot_core.script.operations import CenteringSettings, PlatformOps, SeamOperations
from labbot_core.sim.camera import SimCamera, SimCameraParams
from labbot_core.sim.camera_vision import CameraVision
from labbot_core.sim.devices import Devices, build_devices
from labbot_core.sim.force import SimForceParams, SimForceSensor
from labbot_core.sim.gripper import SimGripper, SimGripperParams
from labbot_core.sim.pa10_arm import SimPa10Arm, SimPa10Params
from labbot_core.sim.platform_ops import SimPlatform, SimPlatformParams
from labbot_core.sim.vision_ops import SimVision, SimVisionParams
from labbot_core.sim.workcell import Workcell, WorkcellOperations
from labbot_core.timing import Scheduler
from labbot_core.vision import VisionSystem

__all__ = ["SimOperations", "SimWorkcell", "build_sim_operations", "build_workcell"]


@dataclass
class SimOperations:
    """The simulated parts, and the operations built on them (``ops``)."""

    arm: SimPa10Arm
    gripper: SimGripper
    force: SimForceSensor
    platform: PlatformOps
    vision: SimVision
    slots: InventorySlots
    ops: SeamOperations


def build_sim_operations(scheduler: Scheduler, config: Config | None = None,
                         lab_map: LabMap | None = None, events: EventBus | None = None,
                         seed: int | None = None, platform: PlatformOps | None = None,
                         inventory: Inventory | None = None) -> SimOperations:
    """Simulated operations; ``seed`` (default ``[sim] seed``) seeds every random draw.

    ``platform`` replaces the plain platform stand-in (the robot passes its real
    motion execution); it must keep ``at``, ``dockings`` and ``docking_error``
    for the vision stand-in. ``inventory`` is the robot's books (default: new).
    """
    cfg = config or load_config()
    lab_map = lab_map or load_map(cfg["robot.map"])
    ss = np.random.SeedSequence(cfg["sim.seed"] if seed is None else seed)
    r_force, r_platform, r_vision = (np.random.default_rng(s) for s in ss.spawn(3))
    arm = SimPa10Arm("arm", scheduler, ArmSettings.from_section(cfg.section("arm")),
                     SimPa10Params.from_section(cfg.section("sim.arm")), events)
    gripper = SimGripper("gripper", scheduler,
                         SimGripperParams.from_section(cfg.section("sim.gripper")), events)
    force = SimForceSensor("force", scheduler, arm,
                           SimForceParams.from_section(cfg.section("sim.force")), r_force, events)
    if platform is None:
        platform = SimPlatform(scheduler, lab_map,
                               SimPlatformParams.from_section(cfg.section("sim.platform_ops")),
                               r_platform, events)
    vision = SimVision(scheduler, platform, arm,  # type: ignore[arg-type]
                       SimVisionParams.from_section(cfg.section("sim.vision_ops")), r_vision)
    slots = InventorySlots(inventory or Inventory.from_config(cfg, events), scheduler)
    ops = SeamOperations(arm, gripper, force, platform, vision, slots,
                         CenteringSettings.from_section(cfg.section("script")))
    return SimOperations(arm, gripper, force, platform, vision, slots, ops)


@dataclass
class SimWorkcell:
    """The simulated lab's arm, tools, camera and devices, and the operations on them."""

    arm: SimPa10Arm
    gripper: SimGripper
    force: SimForceSensor
    devices: Devices
    workcell: Workcell
    vision: CameraVision
    slots: InventorySlots
    ops: WorkcellOperations


def build_workcell(scheduler: Scheduler, config: Config, events: EventBus | None,
                   platform: MotionPlatformOps, inventory: Inventory,
                   seed: int | None = None) -> SimWorkcell:
    """The operations of a robot on the simulated lab: real vision, devices that react."""
    ss = np.random.SeedSequence((config["sim.seed"] if seed is None else seed, 7))
    r_force, r_devices, r_camera, r_moved = (np.random.default_rng(s) for s in ss.spawn(4))
    arm = SimPa10Arm("arm", scheduler, ArmSettings.from_section(config.section("arm")),
                     SimPa10Params.from_section(config.section("sim.arm")), events)
    gripper = SimGripper("gripper", scheduler,
                         SimGripperParams.from_section(config.section("sim.gripper")), events)
    force = SimForceSensor("force", scheduler, arm,
                           SimForceParams.from_section(config.section("sim.force")), r_force,
                           events)
    devices = build_devices(scheduler, config, events, r_devices)
    slots = InventorySlots(inventory, scheduler)
    workcell = Workcell(scheduler, devices, inventory, slots, platform, arm, force,
                        config["script.dir"], r_moved,
                        moved_sigma=config["sim.devices.moved_sigma"],
                        moved_heading_sigma=config["sim.devices.moved_heading_sigma"],
                        grasp_tolerance=config["sim.devices.grasp_tolerance"],
                        needle_clearance=config["sim.devices.needle_clearance"],
                        scan_tolerance=config["sim.devices.scan_tolerance"],
                        events=events)
    camera = SimCamera(scheduler, None, SimCameraParams.from_config(config), r_camera,
                       events=events)
    vision = CameraVision(scheduler, camera, VisionSystem.from_config(config), arm, workcell)
    ops = WorkcellOperations(arm, gripper, force, platform, vision, slots,
                             CenteringSettings.from_section(config.section("script")),
                             workcell)
    return SimWorkcell(arm, gripper, force, devices, workcell, vision, slots, ops)
