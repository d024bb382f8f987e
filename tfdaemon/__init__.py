"""tfdaemon: tire fault detection from ABS wheel speed and torque on the CAN bus."""

__version__ = "0.1.0"

import os as _os

#: The package directory, absolute, taken at import (a later chdir cannot move it).
PACKAGE_DIR = _os.path.dirname(_os.path.abspath(__file__))

if _os.environ.get("TFDAEMON_PURE") == "1":
    from tfdaemon._pure import install as _install

    _install()
