"""tfdaemon: tire fault detection from ABS wheel speed and torque on the CAN bus."""

__version__ = "0.1.0"
