"""Browser dashboard of the DarkRoom tracker and MyoControl motors (docs/dashboard.md).

    from software.dashboard import Dashboard
    dash = Dashboard(session.bus, SessionSource(session), MotorConsole(console)).start()
"""
from .motors import MotorConsole
from .server import Dashboard
from .sources import DrecSource, LiveSource, RecordingSource, SessionSource, SimSource

__all__ = ["Dashboard", "MotorConsole", "RecordingSource", "DrecSource", "SimSource",
           "SessionSource", "LiveSource"]
