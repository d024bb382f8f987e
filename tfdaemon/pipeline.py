"""One frame path for everything: frame -> codec -> engine -> events.

The daemon (live bus), replay (logs, virtual time) and the demo all push frames
through :meth:`Pipeline.feed`, so they share the codec, its integrity checks and
the engine, never a copy of them. Only the time base and the sinks differ.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field
from typing import Any

from tfdaemon.canio.codec import Codec
from tfdaemon.core.engine import Engine, FaultEvent
from tfdaemon.core.types import WheelInputs

ERROR_FRAME = "error_frame"


@dataclass
class PipelineCounts:
    frames: int = 0
    used: int = 0
    error_frames: int = 0
    own_frames: int = 0
    by_id: Counter[int] = field(default_factory=Counter)


class Pipeline:
    """Feeds frames to the codec and the engine and counts what happened."""

    def __init__(self, codec: Codec, engine: Engine) -> None:
        self.codec = codec
        self.engine = engine
        self.counts = PipelineCounts()

    def feed(
        self,
        t_s: float,
        arbitration_id: int,
        data: Any,
        *,
        is_extended: bool = False,
        is_fd: bool = False,
        is_remote: bool = False,
        is_error: bool = False,
    ) -> tuple[WheelInputs | None, list[FaultEvent]]:
        """One frame at engine time ``t_s``; returns the decoded inputs and the events.

        ``data``: any bytes-like payload (the codec copies what it reads).
        """
        c = self.counts
        c.frames += 1
        inp = self.codec.decode(
            arbitration_id,
            data,
            t_s,
            is_extended=is_extended,
            is_fd=is_fd,
            is_remote=is_remote,
            is_error=is_error,
        )
        if is_error:
            c.error_frames += 1
        if inp is None:
            return None, []
        c.used += 1
        return inp, self.engine.on_inputs(inp)

    def rejections(self) -> dict[str, int]:
        """Frames rejected by reason (the codec's counters), zero reasons left out."""
        return {k: v for k, v in self.codec.rejections.items() if v}
