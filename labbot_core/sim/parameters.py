"""Every noise, delay and rate figure of the simulated lab, with its source.

This is the one place those figures live. Tests and benchmarks read them from
the effective configuration; none uses a quieter simulation of its own.
"""

from __future__ import annotations

from labbot_core.config.schema import Key, register

SIM = register("sim", "The simulated lab as a whole.", [
    Key("seed", 1, "Seed of every random draw in the simulated lab.", min=0),
    Key("clock", "realtime", "realtime paces to the wall clock; accelerated jumps from "
        "event to event.", choices=("realtime", "accelerated")),
    Key("speed", 1.0, "Real-time factor of the realtime clock.", min=0.1, max=100.0),
])

PLATFORM_TRUTH = register("sim.platform", "The simulated platform's true kinematics.", [
    Key("wheel_radius_error", 0.002, "1-sigma relative error of each true wheel radius "
        "against the nominal one, drawn once per run.", min=0.0, max=0.05,
        source="assumed: polyurethane drive wheels, +-0.5 mm on 100 mm radius incl. wear"),
    Key("wheel_base_error", 0.003, "1-sigma relative error of the true wheel base (the "
        "contact patches are wide), drawn once per run.", min=0.0, max=0.05,
        source="assumed: 30 mm wide tyre contact patches on a 500 mm base"),
    Key("slip_sigma", 0.005, "1-sigma relative slip of each wheel's ground speed.",
        min=0.0, max=0.2, source="assumed: rubber on lab vinyl floor at <= 0.5 m/s"),
    Key("slip_tau", 0.5, "Correlation time of the wheel slip (Ornstein-Uhlenbeck).",
        unit="s", min=0.01, max=60.0, source="assumed: floor texture at walking pace"),
    Key("rate", 200.0, "Integration rate of the true pose.", unit="Hz", min=50.0,
        max=2000.0, source="chosen: 5 ms steps keep integration error below 0.01 mm"),
])

SIM_MAP = register("sim.map", "How the simulated lab differs from its map.", [
    Key("survey_error", 1.0, "The true reflector posts stand off their surveyed map "
        "positions by a draw of their map sigma times this, once per run.", min=0.0,
        max=10.0, source="the map: each reflector's survey uncertainty (1 sigma)"),
])

# --- sequence scripts (issue 6): gripper, force sensor, and the plain
# --- platform and vision stand-ins that issue 7 replaces with the real ones
# --- (the arm's [sim.arm] is at the end, with the PA-10 arm of issue 7)
SIM_GRIPPER = register("sim.gripper", "Simulated parallel-jaw gripper.", [
    Key("open_time", 0.6, "Time to open the jaws.", unit="s", min=0.0, max=10.0,
        source="assumed: small electric parallel gripper, about 0.5 s stroke"),
    Key("close_time", 0.8, "Time to close the jaws.", unit="s", min=0.0, max=10.0,
        source="assumed: closing slower than opening to grip gently"),
])
SIM_FORCE = register("sim.force", "Simulated wrist force/torque sensor.", [
    Key("noise", 0.15, "Standard deviation of each force component.", unit="N", min=0.0,
        max=10.0, source="assumed: JR3-class 6-axis sensor, about 0.1 N resolution"),
    Key("torque_noise", 0.01, "Standard deviation of each torque component.", unit="Nm",
        min=0.0, max=1.0, source="assumed: JR3-class 6-axis sensor"),
])
SIM_PLATFORM_OPS = register("sim.platform_ops", "Plain platform stand-in for scripts.", [
    Key("mean_speed", 0.35, "Mean speed along a planned path, turns and ramps included.",
        unit="m/s", min=0.01, max=1.5,
        source="assumed: trapezoid to 0.5 m/s with turns in place at the vertices"),
    Key("dock_time", 3.0, "Time for the final turn to the docking heading and settling.",
        unit="s", min=0.0, max=60.0, source="assumed: a 90-degree turn at 45 deg/s plus 1 s"),
    Key("docking_sigma", 0.005, "Standard deviation of the docking position error (per axis).",
        unit="m", min=0.0, max=0.1, source="issue 4's target: p95 position error <= 10 mm"),
    Key("docking_heading_sigma", 0.25, "Standard deviation of the docking heading error.",
        unit="deg", min=0.0, max=5.0, source="issue 4's target: p95 heading error <= 0.5 deg"),
])
SIM_VISION_OPS = register("sim.vision_ops", "Plain vision stand-in for scripts.", [
    Key("frame_time", 0.04, "Time to grab one camera frame.", unit="s", min=0.0, max=1.0,
        source="CCIR-601/PAL: 25 frames per second"),
    Key("process_time", 0.004, "Time to classify one frame.", unit="s", min=0.0, max=1.0,
        source="issue 5's target: at most 4 ms per 768 x 576 frame"),
    Key("offset_sigma", 0.00035, "Standard deviation of a measured displacement (per axis).",
        unit="m", min=0.0, max=0.01, source="issue 5's target: displacement p95 <= 0.7 mm"),
    Key("rotation_sigma", 0.1, "Standard deviation of a measured rotation.", unit="deg",
        min=0.0, max=5.0, source="assumed: COG-based 2-D matching over 30 to 60 mm labels"),
])

# -- CAN bus, wheel drives and gyro (the emulated CAN side: sim/drive_node.py, sim/gyro_node.py)
SIM_CAN = register("sim.can", "The simulated CAN bus of the accelerated mode.", [
    Key("latency", 0.0003, "Delay from sending a frame to its delivery at every other node.",
        unit="s", min=1e-6, max=0.01,
        source="assumed: an 8-byte frame at 500 kbit/s is about 115 bits with stuffing "
        "(0.23 ms on the wire) plus controller delay; no arbitration is modelled"),
])

SIM_DRIVE = register("sim.drive", "The emulated CiA 402 wheel drives.", [
    Key("motor_time_constant", 0.03, "First-order lag of the wheel velocity behind the "
        "drive's ramped demand.", unit="s", min=0.001, max=1.0,
        source="assumed: mechanical time constant of a 150 W brushless servo through a 20:1 "
        "gearbox moving the loaded platform (5-50 ms class)"),
    Key("velocity_noise", 0.003, "White noise on the reported velocity, at the wheel, on top "
        "of the encoder quantisation (one increment per cycle).", unit="rad/s", min=0.0,
        max=1.0,
        source="assumed: encoder line-spacing error and torque ripple, below one "
        "quantisation step (0.016 rad/s at 2000 increments, 20:1 and a 10 ms cycle)"),
    Key("state_delay", 0.004, "Time a drive takes for one CiA 402 state transition.",
        unit="s", min=0.0, max=0.5,
        source="assumed: power-stage enable and brake release of a servo drive take a few ms"),
])

SIM_GYRO = register("sim.gyro", "The emulated yaw-rate gyro.", [
    Key("rate", 100.0, "Frames per second.", unit="Hz", min=1.0, max=1000.0,
        source="datasheet class: KVH DSP-3000 fibre-optic gyro, 100 Hz asynchronous "
        "digital output"),
    Key("noise_density", 1.94e-5, "White rate noise (angle random walk).",
        unit="rad/s/sqrt(Hz)", min=0.0, max=0.1,
        source="datasheet class: DSP-3000-type FOG, ARW 0.0667 deg/sqrt(h) = 4 deg/h/sqrt(Hz) "
        "(published figure, not re-checked here)"),
    Key("bias_sigma", 9.7e-5, "Spread (1 sigma) of the bias each run starts with.",
        unit="rad/s", min=0.0, max=0.1,
        source="datasheet class: FOG bias offset of 20 deg/h at room temperature "
        "(published figure, not re-checked here)"),
    Key("bias_walk", 8.1e-8, "Random walk of the bias.", unit="rad/s/sqrt(s)", min=0.0,
        max=0.01,
        source="datasheet class: bias stability 1 deg/h (4.8e-6 rad/s), reached as a random "
        "walk after about an hour"),
    Key("scale_error", 0.0005, "Constant relative error of the scale factor.", min=-0.1,
        max=0.1,
        source="datasheet class: FOG scale-factor linearity 500 ppm (1 sigma), taken as a "
        "constant error"),
])

# --- SICK LMS-200 emulator (labbot_core/sim/lms200_emulator.py) -------------
LASER = register("sim.laser", "The emulated SICK LMS-200 laser range finders.", [
    Key("range_offset_max", 0.015, "Bound of each scanner's persistent range offset, drawn "
        "once per scanner uniformly within +-this.", unit="m", min=0.0, max=0.1,
        source="datasheet class (LMS200.md): systematic error about +-15 mm, mm mode, 1-8 m"),
    Key("range_scale_max", 0.0005, "Bound of each scanner's persistent range-proportional "
        "error, drawn once uniformly within +-this (0.0005: +-4 mm at 8 m).", min=0.0,
        max=0.01, source="assumed: a small range-dependent share of the datasheet's "
        "systematic error, which does not split it"),
    Key("range_sigma", 0.005, "Statistical range noise (1 sigma), drawn per beam.", unit="m",
        min=0.0, max=0.1,
        source="datasheet class (LMS200.md): statistical error (1 sigma) about 5 mm"),
    Key("reflector_diameter", 0.08, "Diameter of the retro-reflective cylinders centred "
        "at the map's reflector positions.", unit="m", min=0.005, max=0.5,
        source="assumed: the lab's 80 mm retro-reflective posts, a common size for laser "
        "reflector navigation (two or more 1-degree beams hit one at up to 4.5 m)"),
    Key("reply_delay", 0.002, "Time from the end of a request to the start of its ACK "
        "and reply.", unit="s", min=0.0, max=0.1,
        source="assumed: well inside the 60 ms the LMS 2xx drivers allow for the ACK"),
    Key("config_write_time", 0.2, "Time the scanner takes to store a new configuration "
        "(0x77) before it replies.", unit="s", min=0.0, max=10.0,
        source="assumed: a flash write; real drivers allow seconds"),
    Key("baud_switch_time", 0.1, "After its reply to a baud-rate request, the scanner is "
        "deaf (and mute) this long while it switches.", unit="s", min=0.0, max=1.0,
        source="assumed: shorter than the 250 ms the host is told to wait (LMS200.md)"),
    Key("reset_time", 1.0, "Time from the reply to a reset (0x10) to the power-on "
        "message (0x90), during which the scanner does not answer.", unit="s", min=0.0,
        max=30.0, source="assumed: a reboot of the scanner's controller"),
])

# --- simulated wrist camera (vision, issue 5): optics, sensor, chroma, light levels ---
SIM_CAMERA = register("sim.camera", "The simulated wrist camera: optics, sensor, light.", [
    Key("viewing_height", 0.14, "Camera centre above the labels' plane.", unit="m",
        min=0.02, max=1.0, source="paper VI: viewing height about 14 cm"),
    Key("field_width", 0.105, "Width of the field of view on the labels' plane (768 "
        "square pixels; the height follows: 7.9 cm).", unit="m", min=0.01, max=1.0,
        source="paper VI: the camera covers about 10.5 x 8 cm"),
    Key("principal_x", 386.0, "True principal point, column.", unit="px", min=0.0,
        max=768.0, source="assumed: a few pixels off the frame centre, as real lenses are"),
    Key("principal_y", 286.0, "True principal point, row.", unit="px", min=0.0, max=576.0,
        source="assumed: a few pixels off the frame centre"),
    Key("k1", -0.06, "True radial distortion k1 (OpenCV's model).", min=-1.0, max=1.0,
        source="assumed: a little barrel distortion of the wide-angle lens (paper VI), "
        "about 6 px at the corners"),
    Key("tilt_x", 1.2, "Tilt of the optical axis from the vertical, about the picture's "
        "x axis (not in the calibration: the perspective the 2-D model leaves).",
        unit="deg", min=-10.0, max=10.0, source="assumed: mounting tolerance of the camera"),
    Key("tilt_y", -0.8, "Tilt of the optical axis about the picture's y axis.", unit="deg",
        min=-10.0, max=10.0, source="assumed: mounting tolerance of the camera"),
    Key("blur", 0.7, "Optical blur (Gaussian sigma) of lens and sensor.", unit="px",
        min=0.0, max=5.0, source="assumed: PAL microhead camera and small lens"),
    Key("white_level", 200.0, "Sensor output for a white surface in normal light at the "
        "picture centre.", unit="DN", min=1.0, max=255.0,
        source="assumed: exposure keeps white below saturation in normal light"),
    Key("vignetting", 0.25, "Fraction of the light lost at the picture's corners.",
        min=0.0, max=0.9, source="assumed: cos^4 falloff of a wide-angle lens, partly "
        "compensated by the lighting"),
    Key("read_noise", 1.5, "Sensor read noise per colour channel.", unit="DN", min=0.0,
        max=50.0, source="assumed: about 45 dB signal-to-noise ratio of a CCD camera"),
    Key("shot_noise", 0.02, "Shot noise: variance per DN of signal.", unit="DN", min=0.0,
        max=5.0, source="assumed: about 13000 electrons at saturation"),
    Key("chroma_noise", 1.5, "Noise of the analogue chroma signal, U and V, per pixel.",
        unit="DN", min=0.0, max=50.0, source="assumed: S-VHS chroma has less bandwidth and "
        "a lower signal-to-noise ratio than brightness (paper IV.A)"),
    Key("chroma_blur", 1.2, "Horizontal blur of the chroma signal (Gaussian sigma).",
        unit="px", min=0.0, max=10.0,
        source="assumed: S-VHS chroma bandwidth about a quarter of the brightness's"),
    Key("white_balance", [1.02, 1.0, 0.98], "Gains of R, G and B: the camera's residual "
        "white-balance error.", kind="floats", min=0.5, max=2.0,
        source="assumed: a few percent off after automatic white balance"),
    Key("light_overexposed", 2.4, "Illumination 'overexposed' relative to normal.",
        min=0.01, max=10.0, source="assumed: figure 11(a), white surfaces clip"),
    Key("light_normal", 1.0, "Illumination 'normal'.", min=0.01, max=10.0,
        source="paper figure 11(b)"),
    Key("light_dark", 0.3, "Illumination 'dark' relative to normal.", min=0.01, max=10.0,
        source="assumed: figure 11(c)"),
    Key("light_very_dark", 0.1, "Illumination 'very dark' relative to normal.", min=0.01,
        max=10.0, source="assumed: figure 11(d), labels barely above the noise"),
])

# --- the simulated Mitsubishi PA-10 arm (issue 7: labbot_core/sim/pa10_arm.py) ---
SIM_ARM = register("sim.arm", "The simulated Mitsubishi PA-10 arm (labbot_core/sim/pa10_arm.py).", [
    Key("update_period", 0.01, "Servo cycle of cartesian and joint motions: inverse "
        "kinematics, pose updates and force-guard checks, once per cycle.", unit="s",
        min=0.001, max=0.1, source="assumed: a 100 Hz cartesian servo cycle on the control PC "
        "(RCCL-style trajectory generation)"),
    Key("brake_time", 0.4, "Time to release or apply the brakes.", unit="s", min=0.0,
        max=5.0, source="assumed: PA-10 electromagnetic brakes, a fraction of a second"),
    Key("joint_speed_max", [57.0, 57.0, 114.0, 114.0, 360.0, 360.0, 360.0], "Maximum speed "
        "of each joint S1, S2, S3, E1, E2, W1, W2; no motion exceeds them (a cartesian "
        "motion is slowed down until it does not).", kind="floats", unit="deg/s",
        min=1.0, max=720.0,
        source="Mitsubishi PA-10 catalogue figures as commonly quoted (S1, S2 1 rad/s; "
        "S3, E1 2 rad/s; E2, W1, W2 2 pi rad/s); not re-checked against the datasheet"),
])

# --- the simulated lab devices and the culture (issue 7, devices: sim/devices/, sim/culture.py)
SIM_CULTURE = register("sim.culture", "The simulated CHO fed-batch culture and the CEDEX's "
                       "counting noise.", [
    Key("start_day", 0.0, "Age of the culture at clock time 0.", unit="d", min=0.0, max=100.0,
        source="chosen: a run starts at the inoculation"),
    Key("seed_density", 3.0e5, "Viable cell density at the inoculation.", unit="cells/ml",
        min=1.0e3, max=1.0e7,
        source="assumed: typical CHO fed-batch seeding, 0.2 to 0.5e6 cells/ml"),
    Key("seed_viability", 0.97, "Viability of the seed culture.", min=0.01, max=1.0,
        source="assumed: a healthy CHO seed train passes at > 95 % viability"),
    Key("mu_max", 0.75, "Maximum specific growth rate.", unit="1/d", min=0.01, max=5.0,
        source="assumed: CHO doubling times of 20 to 24 h (0.7 to 0.8 per day)"),
    Key("lag", 0.6, "Time constant of the lag phase: the growth rate reaches 63 % of mu_max "
        "after it.", unit="d", min=0.01, max=10.0,
        source="assumed: CHO adapt to fresh medium within about a day"),
    Key("capacity", 1.8e7, "Carrying capacity of the logistic growth (cells the nutrients "
        "allow).", unit="cells/ml", min=1.0e4, max=1.0e9,
        source="assumed: CHO fed-batch peak viable densities of 1 to 2e7 cells/ml on day 8-10"),
    Key("death_rate", 0.01, "Specific death rate while nutrients last.", unit="1/d", min=0.0,
        max=5.0, source="assumed: viability stays at 97-98 % in the growth phase"),
    Key("death_rate_max", 0.12, "Rise of the specific death rate once nutrients run out.",
        unit="1/d", min=0.0, max=5.0,
        source="assumed: CHO fed-batch viability falls to 50-70 % by day 14"),
    Key("depletion_day", 10.0, "Age at which the death rate is half-way up (nutrients "
        "running out).", unit="d", min=0.0, max=100.0,
        source="assumed: a two-week fed-batch turns to the death phase around day 10"),
    Key("depletion_width", 1.0, "Width of the death rate's rise (logistic scale).", unit="d",
        min=0.01, max=20.0, source="assumed: the decline starts over one to two days"),
    Key("lysis_rate", 0.05, "Rate at which dead cells lyse (and leave the trypan-blue "
        "count).", unit="1/d", min=0.0, max=5.0,
        source="assumed: lysis of a few percent of the dead cells per day"),
    Key("cedex_volume", 1.0e-3, "Sample volume the CEDEX images and counts.", unit="ml",
        min=1.0e-6, max=1.0,
        source="assumed: about 1000 cells counted at 1e6 cells/ml (CEDEX: 20 images of a "
        "flow chamber)"),
    Key("cedex_dilution_cv", 0.03, "Relative error (1 sigma) of the CEDEX's sample "
        "aspiration and trypan-blue dilution, common to viable and dead counts.", min=0.0,
        max=0.5, source="assumed: pipetting/dilution CV of a few percent"),
    Key("cedex_misclassification", 0.01, "Probability that a counted cell is taken for the "
        "other class (viable/dead).", min=0.0, max=0.5,
        source="assumed: trypan-blue image classification errors about 1 %"),
])
SIM_DEVICES = register("sim.devices", "The simulated lab devices: times, volumes, contacts.", [
    Key("moved_sigma", 0.002, "People move equipment: each device stands off its taught "
        "place by this (1 sigma, per axis), drawn once per run.", unit="m", min=0.0,
        max=0.05, source="the paper (IV): errors come from localization and from people "
        "moving equipment; assumed: a few millimetres on a bench"),
    Key("moved_heading_sigma", 0.3, "... and turned by this (1 sigma).", unit="deg",
        min=0.0, max=10.0, source="assumed: devices pushed back against a bench's edge"),
    Key("grasp_tolerance", 0.0025, "The gripper takes an item when the tool closes this "
        "near its grasp pose (its jaws centre it); farther off it closes on nothing.",
        unit="m", min=0.0001, max=0.02,
        source="assumed: parallel jaws opened 5 mm wider than a 16 mm Nunc tube"),
    Key("needle_clearance", 0.002, "The pipette's needle must stay this far inside an "
        "item's inner wall when the item is raised onto it, else it meets the rim.",
        unit="m", min=0.0, max=0.01, source="assumed: a 1.2 mm needle with a margin"),
    Key("scan_tolerance", 0.005, "A tube held this near the scanner's reading pose is in "
        "its window.", unit="m", min=0.0005, max=0.05,
        source="assumed: a 1D scanner's window a few millimetres deep"),
    Key("sampler_purge_time", 30.0, "Time the sampler purges its line before it fills.",
        unit="s", min=0.0, max=3600.0,
        source="assumed: a steam-sterilizable sampling valve flushes its dead volume first"),
    Key("sampler_fill_rate", 0.1, "Rate at which the sampler fills the held tube.",
        unit="ml/s", min=0.001, max=10.0, source="assumed: a peristaltic sampling pump, 6 ml/min"),
    Key("sampler_fill_volume", 4.0, "Broth the sampler fills into a tube.", unit="ml",
        min=0.1, max=15.0, source="assumed: enough for a CEDEX count and a 1.5 ml aliquot"),
    Key("pipette_flow", 0.2, "Aspirating and dispensing rate of the pipetting needle.",
        unit="ml/s", min=0.001, max=10.0,
        source="assumed: a syringe pump through a thin needle, 12 ml/min"),
    Key("pipette_capacity", 5.0, "Liquid the pipette can hold.", unit="ml", min=0.1,
        max=50.0, source="assumed: a 5 ml syringe"),
    Key("pipette_rinse_time", 15.0, "Time to rinse the needle (before aspirating another "
        "liquid).", unit="s", min=0.0, max=600.0,
        source="assumed: a wash station flush of a few seconds plus drying"),
    Key("pipette_immersion", 0.002, "How far the needle tip must stay below the liquid's "
        "surface while aspirating.", unit="m", min=0.0, max=0.05,
        source="assumed: liquid handlers keep the tip 1-3 mm under the surface"),
    Key("pipette_clearance", 0.002, "How far the needle tip must stay above a tube's "
        "inner bottom.", unit="m", min=0.0, max=0.05,
        source="assumed: a couple of millimetres so that the needle neither hits the bottom "
        "nor stirs up a pellet"),
    Key("centrifuge_run_time", 300.0, "Run time at speed after the start button.", unit="s",
        min=1.0, max=7200.0,
        source="assumed: cell separation at 200-300 g for 5 minutes"),
    Key("centrifuge_accel_time", 20.0, "Time to reach speed.", unit="s", min=0.0, max=600.0,
        source="assumed: bench-top centrifuge with a swing-out rotor"),
    Key("centrifuge_brake_time", 25.0, "Time from the end of the run (or the stop button) to "
        "standstill.", unit="s", min=0.0, max=600.0,
        source="assumed: bench-top centrifuge, normal brake"),
    Key("centrifuge_unlock_time", 2.0, "Time from standstill until the lid's lock releases.",
        unit="s", min=0.0, max=60.0, source="assumed: the lid lock's solenoid and its check"),
    Key("centrifuge_turn_time", 1.5, "Time to turn the cage by one slot (rotor "
        "positioning).", unit="s", min=0.0, max=60.0,
        source="assumed: slow rotor indexing of a robot-ready centrifuge"),
    Key("centrifuge_pellet_fraction", 0.02, "Share of a centrifuged broth's volume that ends "
        "up as the cell pellet.", min=0.0, max=0.5,
        source="assumed: 1e7 cells/ml of about 2 pl each, loosely packed"),
    Key("cedex_measure_time", 150.0, "Time the CEDEX takes to count one sample.", unit="s",
        min=1.0, max=3600.0,
        source="assumed: CEDEX automated trypan-blue counting, about 2.5 min per sample"),
    Key("cedex_sample_volume", 0.3, "Sample the CEDEX aspirates from a cup (it refuses a "
        "cup with less).", unit="ml", min=0.01, max=1.5,
        source="assumed: the CEDEX needs a few hundred microlitres"),
    Key("scanner_attempt_time", 0.25, "Time of one read attempt of the barcode scanner.",
        unit="s", min=0.01, max=10.0, source="assumed: a laser scanner decodes in a few scans"),
    Key("scanner_read_probability", 0.6, "Probability that one attempt reads a held tube's "
        "barcode (the label seldom faces the scanner squarely).", min=0.0, max=1.0,
        source="assumed: a curved label on a 16 mm tube; the paper moves the tube until read"),
    Key("scanner_shift", 0.002, "How far the tube is moved between read attempts.", unit="m",
        min=0.0, max=0.05, source="paper V.C: the tube is moved a little until read"),
    Key("fridge_alarm_time", 300.0, "The fridge raises an alarm when its lid stays open "
        "longer.", unit="s", min=1.0, max=86400.0,
        source="assumed: lab fridges alarm after a few minutes open"),
    Key("charger_contact_time", 1.0, "Time from docking to charging (contacts settle, the "
        "charger checks the battery).", unit="s", min=0.0, max=60.0,
        source="assumed: a docking charger's contact check"),
    Key("seat_stiffness", 20000.0, "Stiffness when a held tube or cup bottoms in a slot or "
        "holder.", unit="N/m", min=100.0, max=1.0e7,
        source="assumed: a plastic tube in a moulded slot, about 1 mm per 20 N"),
    Key("seat_clearance", 0.001, "Lateral play of a tube slot: a tube off by more meets the "
        "slot's rim.", unit="m", min=0.0, max=0.01,
        source="assumed: racks with a millimetre of play"),
    Key("cedex_clearance", 0.0003, "Lateral play of the CEDEX disk's cup slots.", unit="m",
        min=0.0, max=0.01, source="paper V.C: the rotary disk has very low clearance"),
    Key("button_stiffness", 2000.0, "Stiffness of a device button before it clicks.",
        unit="N/m", min=10.0, max=1.0e6,
        source="assumed: a membrane push button, about 2 mm travel"),
    Key("button_click_force", 4.0, "Force at which a button clicks (switches).", unit="N",
        min=0.1, max=50.0,
        source="assumed: below the 5 N the centrifuge script's CTRL condition waits for"),
    Key("button_stop_stiffness", 50000.0, "Stiffness of a button's end stop after the click.",
        unit="N/m", min=100.0, max=1.0e7, source="assumed: the button bottoms on its housing"),
    Key("needle_stiffness", 3000.0, "Stiffness of the pipette's needle when a held tube's "
        "bottom meets its tip.", unit="N/m", min=10.0, max=1.0e6,
        source="assumed: a long thin steel needle bends"),
    Key("charger_contact_stiffness", 3000.0, "Stiffness of the charger's spring contacts "
        "against the platform.", unit="N/m", min=10.0, max=1.0e6,
        source="assumed: spring-loaded docking contacts, 60 N over 20 mm"),
])
