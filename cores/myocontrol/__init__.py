"""MyoControl: SPI master + integer PID for MyoRobotics motor boards (see docs/myocontrol.md).

Public API: :class:`MyoControl` (top), :func:`regmap` (the RegisterMap), the virtual board
(:mod:`.model`) and the PID reference (:mod:`.reference`).
"""
from .core import MyoControl
from .regs import regmap, MODES, SAFE_STATES

__all__ = ["MyoControl", "regmap", "MODES", "SAFE_STATES"]
