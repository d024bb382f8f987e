"""Scenarios -> plant -> frames through the configured DBC -> logs.

``tfdaemon simulate`` and the demo both turn a simulated drive into the frames a
real vehicle would send: the framer (the codec's inverse) encodes every speed and
torque sample with the configured messages, counters and checksums, at the
sample timestamps the sensor model produced (period, jitter, drops).
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

from tfdaemon.canio.framer import Framer
from tfdaemon.config import Config
from tfdaemon.logio import LogFrame, write_log
from tfdaemon.sim.plant import Drive

#: Messages of one sample are spread by this much, as an ECU sends them back to back.
MESSAGE_SPACING_S = 0.0002


def drive_frames(drive: Drive, cfg: Config) -> Iterator[LogFrame]:
    """The drive's frames in time order, as :class:`LogFrame` on ``cfg.bus.channel``."""
    framer = Framer(cfg)
    ch = cfg.bus.channel
    st, so = drive.speed.t_s.tolist(), drive.speed.omega_rad_s.tolist()
    tt, tq = drive.torque.t_s.tolist(), drive.torque.torque_nm.tolist()
    i = j = 0
    line = 0
    while i < len(st) or j < len(tt):
        # torque first on ties, so the engine has the newest torque with the speed
        if j < len(tt) and (i >= len(st) or tt[j] <= st[i]):
            frames = framer.torque_frames(tt[j], tq[j])
            j += 1
        else:
            frames = framer.speed_frames(st[i], so[i])
            i += 1
        for k, f in enumerate(frames):
            line += 1
            yield LogFrame(
                t_s=round(f.t_s + k * MESSAGE_SPACING_S, 6),
                channel=ch,
                arbitration_id=f.arbitration_id,
                data=f.data,
                is_extended=f.is_extended,
                is_fd=f.is_fd,
                is_remote=False,
                is_error=False,
                line=line,
            )


def write_drive(drive: Drive, cfg: Config, out: Path) -> int:
    """Write the drive as a log (format from the extension); returns the frame count."""
    return write_log(out, drive_frames(drive, cfg))
