"""Imports every module that registers a configuration section.

Add a line here when a part declares a section of its own.
"""

from labbot_core.config import core_sections  # noqa: F401
from labbot_core.hw import camera as hw_camera  # noqa: F401
from labbot_core.hw import settings as hw_settings  # noqa: F401
from labbot_core.lab import inventory as lab_inventory  # noqa: F401
from labbot_core.localization import settings as localization_settings  # noqa: F401
from labbot_core.motion import settings as motion_settings  # noqa: F401
from labbot_core.script import settings as script_settings  # noqa: F401
from labbot_core.server import settings as server_settings  # noqa: F401
from labbot_core.sim import parameters as sim_parameters  # noqa: F401
from labbot_core.store import settings as store_settings  # noqa: F401
from labbot_core.vision import settings as vision_settings  # noqa: F401
