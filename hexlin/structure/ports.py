"""Per-joint base ports, now beside the engines: :mod:`hexlin.engines.ports` (the isolator
as a multi-port between the payload and each base joint); the names stay importable here.
"""

from ..engines.ports import joint_maps, joint_ports, wrench_about_G

__all__ = ["joint_maps", "joint_ports", "wrench_about_G"]
