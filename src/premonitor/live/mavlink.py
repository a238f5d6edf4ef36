"""MAVLink datagrams to :class:`~premonitor.live.base.Fix` objects (pymavlink).

A UDP datagram normally holds one or more whole MAVLink v1 (``0xFE``) or v2
(``0xFD``) frames.  :class:`FrameDecoder` scans each datagram on its own (a bad
datagram cannot leave a half frame behind to swallow the next one): at every
start marker it cuts a frame of the length its header announces and asks
pymavlink's :meth:`MAVLink.decode` to check the CRC and unpack it; when that
fails (garbage, a cut frame, a flipped bit) it resumes one byte later, as the C
parser does.  A frame with a message id the dialect does not know cannot be
checked (its CRC seed is unknown), so it is counted as ``unknown_frames`` and
scanning also resumes one byte later: an unverifiable length never swallows
the frame behind it.  The dialect is ``ardupilotmega`` (a superset of
``common``), so ArduPilot and PX4 streams are mostly known messages.  Nothing
raised by pymavlink escapes.
"""

from __future__ import annotations

from dataclasses import dataclass

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from premonitor.live.base import GLOBAL_POSITION_INT, LOCAL_POSITION_NED, Fix

_V1, _V2 = 0xFE, 0xFD
_SIGNED = 0x01


@dataclass
class DecodeCounts:
    """What one or more datagrams held.

    Attributes
    ----------
    messages : int
        Frames that decoded (CRC good, known message id).
    bad_frames : int
        Start markers whose frame did not decode (bad CRC, cut short, ...).
    unknown_frames : int
        Frames with a message id the dialect does not know (not checkable).
    garbage_bytes : int
        Bytes that belonged to no decoded frame.
    """

    messages: int = 0
    bad_frames: int = 0
    unknown_frames: int = 0
    garbage_bytes: int = 0


def _frame_length(data: bytes, pos: int) -> int | None:
    """Length of the frame announced at ``pos`` (None if the header is cut)."""
    n = len(data) - pos
    if data[pos] == _V1:
        return data[pos + 1] + 8 if n >= 2 else None
    if n < 3:
        return None
    return data[pos + 1] + 12 + (13 if data[pos + 2] & _SIGNED else 0)


class FrameDecoder:
    """Decode MAVLink frames out of datagrams, resynchronising after bad bytes.

    Parameters
    ----------
    mav : pymavlink MAVLink, optional
        The parser whose :meth:`decode` checks and unpacks frames (a fresh
        ``ardupilotmega`` dialect parser by default; pass one with signing set up to
        check signatures).
    """

    def __init__(self, mav=None) -> None:
        self.mav = mav if mav is not None else mavlink2.MAVLink(None)
        self.mav.robust_parsing = True

    def decode(self, data: bytes, counts: DecodeCounts | None = None) -> list:
        """All messages in ``data``, in order.

        Parameters
        ----------
        data : bytes
            One datagram.
        counts : DecodeCounts, optional
            Incremented with what was found.

        Returns
        -------
        list of pymavlink messages
        """
        counts = counts if counts is not None else DecodeCounts()
        data = bytes(data)
        out = []
        pos, n, used = 0, len(data), 0
        while pos < n:
            if data[pos] not in (_V1, _V2):
                pos += 1
                continue
            length = _frame_length(data, pos)
            if length is None or pos + length > n:
                counts.bad_frames += 1
                pos += 1
                continue
            try:
                msg = self.mav.decode(bytearray(data[pos:pos + length]))
            except Exception:  # MAVError, struct.error, anything: never fatal
                msg = None
            if msg is None or isinstance(msg, (mavlink2.MAVLink_bad_data, mavlink2.MAVLink_unknown)):
                if isinstance(msg, mavlink2.MAVLink_unknown):
                    counts.unknown_frames += 1
                else:
                    counts.bad_frames += 1
                pos += 1
                continue
            out.append(msg)
            counts.messages += 1
            used += length
            pos += length
        counts.garbage_bytes += n - used
        return out


def fix_from_message(msg) -> Fix | None:
    """A :class:`Fix` from a ``LOCAL_POSITION_NED`` or ``GLOBAL_POSITION_INT`` message.

    Parameters
    ----------
    msg : pymavlink message

    Returns
    -------
    Fix or None
        None for any other message type or one whose fields cannot be read.
        Non-finite ``LOCAL_POSITION_NED`` values are kept (the monitor skips
        them with a reason).
    """
    try:
        kind = msg.get_type()
        if kind == LOCAL_POSITION_NED:
            return Fix(int(msg.get_srcSystem()), int(msg.get_srcComponent()), kind, int(msg.time_boot_ms),
                       float(msg.x), float(msg.y), float(msg.vx), float(msg.vy))
        if kind == GLOBAL_POSITION_INT:
            return Fix(int(msg.get_srcSystem()), int(msg.get_srcComponent()), kind, int(msg.time_boot_ms),
                       msg.lat * 1e-7, msg.lon * 1e-7, msg.vx * 0.01, msg.vy * 0.01)
    except Exception:
        return None
    return None


def encode_local_position_ned(system_id: int, time_boot_ms: int, north: float, east: float,
                              v_north: float, v_east: float, down: float = 0.0, v_down: float = 0.0,
                              component_id: int = 1, sequence: int = 0) -> bytes:
    """A packed ``LOCAL_POSITION_NED`` v2 frame (for senders, simulators and tests)."""
    mav = mavlink2.MAVLink(None, srcSystem=system_id, srcComponent=component_id)
    mav.seq = sequence % 256
    msg = mav.local_position_ned_encode(int(time_boot_ms), float(north), float(east), float(down),
                                        float(v_north), float(v_east), float(v_down))
    return bytes(msg.pack(mav))


def encode_global_position_int(system_id: int, time_boot_ms: int, lat: float, lon: float,
                               v_north: float, v_east: float, alt_m: float = 0.0,
                               component_id: int = 1, sequence: int = 0) -> bytes:
    """A packed ``GLOBAL_POSITION_INT`` v2 frame; ``lat``/``lon`` in degrees, velocities m/s."""
    mav = mavlink2.MAVLink(None, srcSystem=system_id, srcComponent=component_id)
    mav.seq = sequence % 256
    alt = int(round(alt_m * 1000))
    msg = mav.global_position_int_encode(int(time_boot_ms), int(round(lat * 1e7)), int(round(lon * 1e7)), alt, alt,
                                         int(round(v_north * 100)), int(round(v_east * 100)), 0, 65535)
    return bytes(msg.pack(mav))
