"""ASAM MDF4 (``.mf4``) CAN bus logging, the format of CANedge and Vector loggers.

Read through python-can's :class:`can.MF4Reader`, which is built on asammdf (the
``mf4`` extra: ``pip install 'tfdaemon[mf4]'``), and made to behave like the other
readers: every record is a frame or a counted skip, and nothing raises a bare
traceback.

What a record is, and what ``LogFrame.t_s`` and ``.channel`` mean:

* a record is one event of the file's CAN bus-logging channel groups
  (``CAN_DataFrame``, ``CAN_RemoteFrame``, ``CAN_ErrorFrame``; classic and FD), in
  time order across the groups (python-can merges them); ``line`` is its index from 1;
* ``t_s`` is absolute: the header's start time plus the record's time stamp;
* ``BusChannel`` N is ``"can<N>"``, as python-can numbers it (its MF4Writer stores
  ``can0`` as 0); a record without one is ``"can0"``. CANedge numbers its ports from
  1, so its CAN 1 is ``can1``: set ``bus.channel`` to match.

MDF4 is a seekable binary format: a gzipped ``.mf4.gz`` is refused (decompress it
first) rather than read through a stream that seeks back and forth.
"""

from __future__ import annotations

import gc
import os
import sys
from collections.abc import Callable, Collection, Iterator
from typing import Any

from tfdaemon.errors import LogFormatError
from tfdaemon.logio.frame import LogFrame, LogStats, OnSkip, SkipCounter, channel_set
from tfdaemon.logio.pycan import _Channels, record_frame

__all__ = ["MF4_EXTRA_HINT", "iter_mf4", "open_mf4_reader"]

#: what to do when asammdf is missing
MF4_EXTRA_HINT = "reading .mf4 logs needs asammdf: pip install 'tfdaemon[mf4]'"


def open_mf4_reader(source: str) -> Any:
    """python-can's MF4Reader on ``source``, or a LogFormatError saying why not."""
    try:
        import asammdf  # noqa: F401  (python-can's reader needs it)
    except ImportError as exc:
        raise LogFormatError(f"{source}: {MF4_EXTRA_HINT}") from exc
    import can

    if not os.path.isfile(source):
        raise LogFormatError(f"{source}: cannot open: no such file")
    try:
        return can.MF4Reader(source)
    except Exception as exc:  # asammdf raises many kinds on a file that is not MDF4
        why = f"{type(exc).__name__}: {exc}"
    # asammdf's half-built MDF4 object complains from __del__ (an AttributeError
    # printed as "Exception ignored in ..."), which on a command line reads like a
    # traceback: free it here, with that one complaint silenced
    hook = sys.unraisablehook
    sys.unraisablehook = _quiet_mdf_del(hook)
    try:
        gc.collect()
    finally:
        sys.unraisablehook = hook
    raise LogFormatError(f"{source}: not an MDF4 file: {why}")


def _quiet_mdf_del(hook: Callable[[Any], object]) -> Callable[[Any], object]:
    def quiet(unraisable: Any) -> None:
        obj = getattr(unraisable, "object", None)
        if getattr(obj, "__qualname__", "") != "MDF4.__del__":
            hook(unraisable)

    return quiet


def iter_mf4(
    reader: Any,
    *,
    source: str,
    channels: Collection[str] | None = None,
    on_skip: OnSkip | None = None,
    strict: bool = False,
    stats: LogStats | None = None,
    on_end: Callable[[], object] | None = None,
) -> Iterator[LogFrame]:
    """The frames of an open MF4Reader (:func:`open_mf4_reader`), in time order.

    :raises LogFormatError: (while iterating) naming the record where the file could
        not be read on; or, when ``strict``, at the first record that is no valid
        frame.
    """
    st = stats if stats is not None else LogStats(path=source)
    skip = SkipCounter(source, st, on_skip, strict)
    keep = channel_set(channels)
    chan = _Channels(0)
    rec = 0
    frames = 0
    try:
        try:
            gen = iter(reader)
        except Exception as exc:
            raise LogFormatError(
                f"{source}: cannot read the bus logging: {type(exc).__name__}: {exc}"
            ) from exc
        while True:
            try:
                msg = next(gen)
            except StopIteration:
                break
            except Exception as exc:  # asammdf cannot read the file on
                raise LogFormatError(
                    f"{source}: record {rec + 1}: {type(exc).__name__}: {exc}") from exc
            rec += 1
            res = record_frame(msg, rec, chan, 0.0, skip, keep)
            if res is not None:
                frames += 1
                yield res
    finally:
        st.lines += rec
        st.frames += frames
        if on_end is not None:
            on_end()
