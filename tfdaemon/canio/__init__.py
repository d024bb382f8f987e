"""The CAN edge: DBC codec, checksums, alarm frames.

Nothing here imports python-can: frames go in as (arbitration_id, data, timestamp, flags)
and come out as (arbitration_id, bytes); the daemon's bus layer owns ``can.Message``.
"""
