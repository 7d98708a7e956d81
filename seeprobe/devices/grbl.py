"""GRBL 1.1 / grblHAL motion controller over a serial line (pyserial).

What a rig expects from the driver, in order:

1. open the port (``/dev/ttyUSB0``, ``COM3``, or any pyserial URL such as
   ``socket://grblhal.local:23``); an Arduino resets when the port opens, so wait for the
   start-up banner ``Grbl 1.1h ['$' for help]``; a board that does not reset (native USB,
   telnet) gets a soft reset (Ctrl-X) and we wait again;
2. read the build info (``$I``: version, receive-buffer size, grblHAL's axis letters) and the
   settings (``$$``: report mask, inches, steps/mm) into the provenance;
3. unlock with ``$X`` when the controller starts in Alarm, or home with ``$H`` when the
   protocol asks for homing; ``G21 G90 G94`` (mm, absolute, feed per minute);
4. per move stream ``G1 X.. Y.. F..`` and a ``G4 P0`` (its ``ok`` arrives only once the
   planner is empty, so a later ``Idle`` cannot be the one before the move started), either
   send-response or character-counting against the 128-byte receive buffer; poll ``?`` while
   waiting (each status report goes to :attr:`GrblController.on_status`), and return the
   position of the first ``Idle`` report after the last ``ok`` -- the motor values the
   experiments record;
5. on ``error:N`` / ``ALARM:N`` / silence / a lost line stop safely (feed hold ``!``, wait until
   the hold has decelerated -- ``Hold:0`` -- then soft reset Ctrl-X where motion may still be
   queued) and raise :class:`DeviceFault` whose one-line message names the port, the meaning
   from the answering firmware's tables and the last command.

Real lines lose characters: an ``ok`` that never arrives leaves a line unacknowledged while
the controller idles at the target. Every such line is accounted for: once the controller has
been ``Idle`` with empty buffers (``Bf:``) for ``timeout_s`` and lines are still unanswered,
they count as done when the position read back matches the command (an event says so), and
otherwise the run stops naming the line. A few garbled status reports are tolerated.

What the driver saw that a run should keep (an acknowledgement recovered, where an abort
stopped, an alarm after which the machine position may be lost, homing) is collected in
:attr:`GrblController.events` as ``(kind, message)`` for the run's event log.

Positions are work coordinates (what ``G1`` commands), keyed by lower-case axis letter, mm for
X Y Z and degrees for A B C. With ``$10=0`` the controller reports ``WPos`` directly; otherwise
``MPos`` minus the last ``WCO`` seen. Both are kept in every :class:`GrblStatus`.
"""

from __future__ import annotations

import re
import time
from collections import deque
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, Literal

import serial

from seeprobe.devices.base import DeviceFault
from seeprobe.devices.grbl_codes import GRBL_1_1, FirmwareCodes, axis_settings, firmware_codes, setting_number

#: Grbl 1.1's serial receive ring buffer; it holds ``RX_BUFFER_BYTES - 1`` characters.
RX_BUFFER_BYTES = 128
#: Grbl's line buffer: longer lines are refused with ``error:11``.
MAX_LINE_CHARS = 80

#: Dwell 0: its ``ok`` comes once the planner is empty (every move before it is done).
SYNC_LINE = "G4 P0"

STATUS_QUERY = b"?"
FEED_HOLD = b"!"
SOFT_RESET = b"\x18"

Streaming = Literal["send-response", "character-counting"]

_BANNER = re.compile(r"^(Grbl(?:HAL)?)\s+(\S+)\s*\[.*\]", re.IGNORECASE)
_ALARM = re.compile(r"^ALARM:(\d+)", re.IGNORECASE)
_ERROR = re.compile(r"^error:(\d+)", re.IGNORECASE)
_SETTING = re.compile(r"^\$(\d+)=([-+0-9.eE]+)")
_LINEAR_AXES = frozenset("xyzuvw")
_MOVE_WORD = re.compile(r"([XYZABCUVW])(-?\d+(?:\.\d*)?)")

#: Consecutive unparseable status reports tolerated (line noise) before a fault.
MAX_BAD_STATUS = 3

#: Event kinds (the run's event log): position-lost is what ``--resume`` looks for.
EVENT_DEVICE = "device"
EVENT_POSITION_LOST = "position-lost"
EVENT_HOMED = "homed"
EVENT_POSITION_CONFIRMED = "position-confirmed"


class PositionUnknown(DeviceFault):
    """The controller is in an alarm after which its position may be lost, and the protocol
    neither homes (``device.homing``) nor confirms the position (``device.confirm_position``)."""


@dataclass(frozen=True)
class GrblStatus:
    """One realtime status report ``<State|MPos:...|...>``, parsed.

    Positions are keyed by lower-case axis letter, in mm (linear) or degrees (rotary),
    already converted from inches when the controller reports inches (``$13=1``).
    """

    state: str  #: ``Idle``, ``Run``, ``Hold``, ``Jog``, ``Alarm``, ``Door``, ``Check``, ``Home``, ``Sleep``
    substate: int | None  #: the ``N`` of ``Hold:N`` / ``Door:N``
    machine: dict[str, float] | None  #: MPos
    work: dict[str, float] | None  #: WPos (reported, or MPos - WCO)
    wco: dict[str, float] | None  #: work coordinate offset in this report, if any
    feed_mm_min: float | None
    planner_blocks_free: int | None
    rx_bytes_free: int | None
    t_s: float  #: time.monotonic() when the report was read
    raw: str


def _axis_values(values: str, axes: Sequence[str], inches: bool, report: str,
                 ) -> dict[str, float]:
    """``"1.000,2.000,0.000"`` of a status report per axis, linear axes in mm."""
    numbers = [float(v) for v in values.split(",")]
    if len(numbers) != len(axes):
        raise ValueError(
            f"status report has {len(numbers)} axis values, the controller's axes are "
            f"{''.join(axes).upper()}: {report!r}"
        )
    return {a: n * (25.4 if inches and a in _LINEAR_AXES else 1.0)
            for a, n in zip(axes, numbers, strict=True)}


def parse_status(report: str, axes: Sequence[str], *, wco: Mapping[str, float] | None = None,
                 inches: bool = False) -> GrblStatus:
    """Parse a Grbl 1.1 status report.

    Parameters
    ----------
    report : str
        The line, e.g. ``"<Run|MPos:1.000,2.000,0.000|Bf:14,120|FS:600,0|WCO:0,0,0>"``.
    axes : sequence of str
        The controller's axis letters in report order (``"xyz"``, grblHAL ``"xyzabc"``).
    wco : mapping, optional
        The last work coordinate offset seen, used when this report carries none.
    inches : bool
        The controller reports inches (``$13=1``); linear axes are converted to mm.

    Returns
    -------
    GrblStatus

    Raises
    ------
    ValueError
        If the text is not a status report or its axis count differs from ``axes``.
    """
    text = report.strip()
    if not (text.startswith("<") and text.endswith(">")):
        raise ValueError(f"not a status report: {report!r}")
    fields = text[1:-1].split("|")
    state, _, sub = fields[0].partition(":")
    axes = [a.lower() for a in axes]

    def vector(values: str) -> dict[str, float]:
        return _axis_values(values, axes, inches, report)

    machine = work = this_wco = None
    feed = blocks = rx = None
    for item in fields[1:]:
        key, _, value = item.partition(":")
        if key == "MPos":
            machine = vector(value)
        elif key == "WPos":
            work = vector(value)
        elif key == "WCO":
            this_wco = vector(value)
        elif key in ("FS", "F"):
            feed = float(value.split(",")[0]) * (25.4 if inches else 1.0)
        elif key == "Bf":
            blocks_text, _, rx_text = value.partition(",")
            blocks, rx = int(blocks_text), int(rx_text) if rx_text else None
    offset = this_wco if this_wco is not None else wco
    if offset is not None:
        if machine is not None and work is None:
            work = {a: machine[a] - offset.get(a, 0.0) for a in axes}
        elif work is not None and machine is None:
            machine = {a: work[a] + offset.get(a, 0.0) for a in axes}
    return GrblStatus(state=state, substate=int(sub) if sub.isdigit() else None, machine=machine,
                      work=work, wco=this_wco, feed_mm_min=feed, planner_blocks_free=blocks,
                      rx_bytes_free=rx, t_s=time.monotonic(), raw=text)


def format_move(target: Mapping[str, float], feed_mm_min: float) -> str:
    """The G-code line of a feed move, e.g. ``G1 X10.0000 A-5.0000 F600``."""
    # + 0.0 turns -0.0 into 0.0: "Z0.0000", not "Z-0.0000"
    words = " ".join(f"{axis.upper()}{round(float(value), 4) + 0.0:.4f}"
                     for axis, value in target.items())
    return f"G1 {words} F{feed_mm_min:g}"


def move_target(line: str) -> dict[str, float]:
    """The axis words of a G-code line, e.g. ``{"x": 1.0, "a": -2.5}`` for ``G1 X1 A-2.5 F600``.

    Examples
    --------
    >>> move_target("G1 X1.0000 A-2.5000 F600")
    {'x': 1.0, 'a': -2.5}
    >>> move_target("G4 P0")
    {}
    """
    return {axis.lower(): float(value) for axis, value in _MOVE_WORD.findall(line.upper())}


@dataclass
class _Exchange:
    """Book-keeping of one streaming exchange."""

    to_send: deque[str]
    pending: deque[str] = field(default_factory=deque)  #: sent, not answered yet
    replies: list[str] = field(default_factory=list)
    commanded: dict[str, float] = field(default_factory=dict)  #: where the sent lines lead
    idle_since: float | None = None  #: Idle, buffers empty, lines unanswered since


class GrblController:
    """A GRBL 1.1 / grblHAL controller on a serial port; implements ``MotionController``.

    Parameters
    ----------
    port : str
        Device path (``/dev/ttyUSB0``, ``COM3``) or pyserial URL (``socket://host:23``).
    baud : int
        Line speed; Grbl 1.1 ships at 115200.
    timeout_s : float
        Longest silence tolerated from the controller while it should answer, and longest
        stay in ``Hold``/``Door`` during a move.
    homing : bool
        Run the homing cycle ``$H`` on connect (needs ``$22=1`` on the controller).
    feed_mm_min : float
        Feed rate of every ``G1``.
    streaming : {"send-response", "character-counting"}
        Wait for each ``ok`` before the next line, or keep the 128-byte receive buffer full.
    axes : str, optional
        The controller's axis letters in report order; default from grblHAL's ``[AXS:..]``
        build info, else ``"xyz"`` (Grbl 1.1).
    boot_wait_s : float
        How long to wait for the banner after opening before sending a soft reset.
    poll_interval_s : float
        Period of the ``?`` status polls while waiting.
    rx_buffer_bytes : int, optional
        Receive-buffer size; default from ``$I``'s ``[OPT:..]``, else 128.
    homing_timeout_s : float
        Longest silence tolerated during ``$H`` (some builds do not report status while
        homing, and a long machine takes a while to find its switches).
    confirm_position : bool
        The operator has checked the machine position: an alarm after which the position may
        be lost (reset during motion, hard limit, ...) is unlocked with ``$X`` instead of
        refused. Ignored when ``homing`` (homing re-establishes the position).
    """

    driver = "grbl"

    def __init__(self, port: str, *, baud: int = 115200, timeout_s: float = 10.0,
                 homing: bool = False, feed_mm_min: float = 600.0,
                 streaming: Streaming = "send-response", axes: str | Sequence[str] | None = None,
                 boot_wait_s: float = 2.5, poll_interval_s: float = 0.02,
                 rx_buffer_bytes: int | None = None, homing_timeout_s: float = 120.0,
                 confirm_position: bool = False) -> None:
        self.port = str(port)
        self.baud = int(baud)
        self.timeout_s = float(timeout_s)
        self.homing = bool(homing)
        self.feed_mm_min = float(feed_mm_min)
        self.streaming: Streaming = streaming
        self.boot_wait_s = float(boot_wait_s)
        self.poll_interval_s = float(poll_interval_s)
        self.homing_timeout_s = float(homing_timeout_s)
        self.confirm_position = bool(confirm_position)
        #: Code tables of the firmware that answered (from the banner).
        self.codes: FirmwareCodes = GRBL_1_1
        #: ``(kind, message)`` for the run's event log; :meth:`take_events` empties it.
        self.events: list[tuple[str, str]] = []
        self.alarm_code: int | None = None  #: last ``ALARM:N`` seen on this connection
        self.bad_status_lines = 0  #: unparseable status reports seen (all, tolerated or not)
        self._bad_status_run = 0
        self.planner_blocks: int | None = None  #: from ``$I``'s ``[OPT:..]``
        self._axes_given = tuple(a.lower() for a in axes) if axes else None
        self.axes: tuple[str, ...] = self._axes_given or ("x", "y", "z")
        self._rx_given = rx_buffer_bytes
        self.rx_buffer_bytes = rx_buffer_bytes or RX_BUFFER_BYTES
        self._serial: serial.SerialBase | None = None
        self._rxbuf = bytearray()
        self._wco: dict[str, float] | None = None
        self._inches = False
        self._in_motion = False
        self._held_since: float | None = None
        self.banner: str | None = None
        self.build_info: dict[str, str] = {}
        self.settings: dict[int, float] = {}
        self.messages: list[str] = []
        self.unlocked_alarm = False
        self.homed = False
        self._moved_since_home = False
        self.last_command: str | None = None
        self.last_status: GrblStatus | None = None
        #: Called with every status report (progress display, logging).
        self.on_status: Callable[[GrblStatus], None] | None = None

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_config(cls, device_section: Mapping[str, Any]) -> GrblController:
        """Build from a protocol's ``device`` section (``port, baud, timeout_s, homing,
        feed_mm_min, streaming``; other keys, such as simulated-model parameters, are ignored).

        Raises
        ------
        ValueError
            If ``port`` is missing (bad input, exit 2; the protocol schema checks the values).
        """
        port = device_section.get("port")
        if not port:
            raise ValueError(
                "device.port: required for driver 'grbl' (e.g. --set device.port=/dev/ttyUSB0; "
                "'seeprobe devices' lists the serial ports)"
            )
        optional = {
            key: device_section[key]
            for key in ("baud", "timeout_s", "homing", "feed_mm_min", "streaming",
                        "confirm_position")  # the protocol's DeviceBase fields
            if device_section.get(key) is not None
        }
        return cls(str(port), **optional)

    # ------------------------------------------------------------------ MotionController
    def connect(self) -> None:
        """Open the port, wait for the banner (soft-reset if none), read ``$I`` and ``$$``,
        unlock or home, and set ``G21 G90 G94``.

        Raises
        ------
        PositionUnknown
            The controller is in an alarm after which the position may be lost (reset during
            motion, hard limit, probe fail, ...; the firmware's table says which) and neither
            ``homing`` nor ``confirm_position`` is set. The port is released.
        DeviceFault
            No banner, old firmware, no answer.
        """
        try:
            # exclusive: a second run on the same controller fails to open instead of
            # interleaving its G-code with ours
            self._serial = serial.serial_for_url(
                self.port, baudrate=self.baud, timeout=0.005, write_timeout=self.timeout_s,
                exclusive=True,
            )
        except (serial.SerialException, OSError, ValueError) as exc:
            raise DeviceFault(f"GRBL on {self.port}: cannot open the port ({_reason(exc)})") from None
        try:
            self._handshake()
        except BaseException:
            self.close()  # a refused or failed connect releases the port
            raise

    def _banner(self) -> str | None:
        """The start-up banner after the reset on open, else after a soft reset (Ctrl-X)."""
        self._rxbuf.clear()
        banner = self._await_banner(self.boot_wait_s)
        if banner is None:  # no reset on open (native USB, telnet): reset it ourselves
            self.last_command = "Ctrl-X (soft reset)"
            self._write(SOFT_RESET)
            banner = self._await_banner(self.timeout_s)
        return banner

    def _handshake(self) -> None:
        banner = self._banner()
        if banner is None:
            raise DeviceFault(
                f"GRBL on {self.port}: no start-up banner within {self.timeout_s:g} s after opening "
                f"and a soft reset (Ctrl-X); is a GRBL controller on this port at {self.baud} baud?"
            )
        self.banner = banner
        self.codes = firmware_codes(banner)
        firmware, version = _BANNER.match(banner).groups()
        if firmware.lower() == "grbl" and version < "1.1":
            raise DeviceFault(
                f"GRBL on {self.port}: firmware {banner!r} speaks the older Grbl protocol "
                "(status reports changed in 1.1); flash Grbl 1.1 or grblHAL"
            )
        self._read_build_info()
        self._read_settings()
        status = self._query_status()
        if status.state == "Alarm":
            self._leave_alarm(status)
        elif self.homing:
            self.home()
        self._stream(["G21 G90 G94"])
        self._prime_wco()

    def _leave_alarm(self, status: GrblStatus) -> None:
        """Home, unlock, or refuse, after what the alarm means for the machine position.

        The code is grblHAL's ``Alarm:N`` substate, else the ``ALARM:N`` seen on this
        connection (around the banner). Grbl 1.1 announces an alarm once, when it happens:
        a lock after power-up or after a reset carries no code, and is unlocked as before.
        """
        code = status.substate if status.substate is not None else self.alarm_code
        if self.homing:
            self.home()
            return
        what = self.codes.alarm_message(code).split(": ")[0] if code is not None else "its alarm lock"
        if code is not None and not self.codes.keeps_position(code):
            if not self.confirm_position:
                raise PositionUnknown(
                    f"GRBL on {self.port}: the controller is in {what}, after which "
                    "the machine position may be lost; home it (device.homing: true, needs $22=1) "
                    "or check the position and confirm it (device.confirm_position: true)"
                )
            self._event(EVENT_POSITION_CONFIRMED,
                        f"{what}: unlocked with $X on the operator's confirmation "
                        "of the machine position (device.confirm_position)")
        else:
            self._event(EVENT_DEVICE, f"unlocked {what} with $X (position kept)")
        self._stream(["$X"])
        self.unlocked_alarm = True

    def home(self) -> None:
        """Run the homing cycle ``$H`` (blocks until the controller answers ``ok``).

        A no-op when the controller was homed (by :meth:`connect` with ``homing``) and has
        not moved since: a second cycle would find the same switches.
        """
        if self.homed and not self._moved_since_home:
            return
        silence_s = max(self.timeout_s, self.homing_timeout_s)
        self._stream(["$H"], poll=True, motion=True, silence_s=silence_s)
        self.homed = True
        self._moved_since_home = False
        self.alarm_code = None
        self._event(EVENT_HOMED, f"homed ($H) at {_where(self._position_of(self._query_status()))}")

    def move_to(self, target: Mapping[str, float]) -> dict[str, float]:
        """Feed-move to ``target`` (axis letter -> mm or deg), wait until Idle, return the
        position the controller reports (all its axes)."""
        return self.move_path([target])

    def move_path(self, targets: Sequence[Mapping[str, float]]) -> dict[str, float]:
        """Stream several feed moves (e.g. a collision-free approach: lift Z, turn A/C, lower Z)
        and wait once until Idle at the last one; return the reported position."""
        if not targets:
            return self.position()
        lines = []
        final: dict[str, float] = {}
        for target in targets:
            move = {str(k).lower(): float(v) for k, v in target.items()}
            unknown = sorted(set(move) - set(self.axes))
            if unknown:
                raise DeviceFault(
                    f"GRBL on {self.port}: the controller has axes {''.join(self.axes).upper()}, "
                    f"cannot move {', '.join(a.upper() for a in unknown)}"
                )
            if move:
                lines.append(format_move(move, self.feed_mm_min))
                final.update(move)
        self._moved_since_home = True
        self._stream([*lines, SYNC_LINE], poll=True, motion=True)
        status = self._wait_idle()
        position = self._position_of(status)
        off = self._off_target(position, final)
        if off:
            worst = ", ".join(f"{a.upper()}{position[a]:.4f} (commanded {final[a]:.4f})" for a in off)
            raise DeviceFault(
                f"GRBL on {self.port}: stopped Idle away from the target: {worst} "
                f"(last command '{self.last_command}')"
            )
        return position

    def position(self) -> dict[str, float]:
        """The current work position from a status report."""
        return self._position_of(self._query_status())

    def abort(self) -> None:
        """Stop safely: feed hold ``!``, wait until the hold has decelerated (``Hold:0``, at most
        :meth:`stop_time_s`), then soft reset Ctrl-X (flushes the queued moves; after a
        completed hold Grbl keeps the position, during ``Hold:1`` it raises ALARM:3). Where the
        machine stopped goes to :attr:`events`. Best effort; never raises."""
        if self._serial is None:
            return
        try:
            self._abort()
        except Exception:  # noqa: BLE001 - abort is the last resort; the original fault matters
            pass
        finally:
            self._in_motion = False

    def _abort(self) -> None:
        before = self.last_status
        self._write(FEED_HOLD)
        t0 = time.monotonic()
        bound_s = self.stop_time_s(before)
        stopped: GrblStatus | None = None
        heard = t0
        try:
            while stopped is None and time.monotonic() - t0 < bound_s:
                if time.monotonic() - heard > self.timeout_s:
                    break  # a silent controller: waiting longer tells nothing
                self._write(STATUS_QUERY)
                line = self._readline(self.poll_interval_s * 2)
                heard = time.monotonic() if line else heard
                if line and (match := _ALARM.match(line)):
                    self._note_alarm(int(match.group(1)))
                status = self._tolerant_status(line) if line and line.startswith("<") else None
                if status is not None and (
                    (status.state == "Hold" and status.substate == 0)
                    or status.state in ("Idle", "Alarm")
                    or (status.state == "Door" and status.substate in (0, 1))
                ):
                    stopped = status
        finally:  # whatever happened while waiting, the queued moves must go
            waited_s = time.monotonic() - t0
            self._write(SOFT_RESET)
        deadline = time.monotonic() + max(min(self.timeout_s, 2.0), 0.5)
        while (left := deadline - time.monotonic()) > 0 and (line := self._readline(left)):
            if match := _ALARM.match(line):
                self._note_alarm(int(match.group(1)))
            elif _BANNER.match(line):
                self._collect_startup_messages()
                break
        start = f" from {_where(self._position_of(before))}" if _has_position(before) else ""
        if stopped is None:
            self._event(EVENT_POSITION_LOST, f"abort: the feed hold{start} did not complete within "
                        f"{bound_s:.1f} s; soft reset while decelerating (position may be lost)")
            return
        self._event(EVENT_DEVICE, f"abort: feed hold{start}; stopped ({stopped.raw[1:].split('|')[0]}"
                    f") at {_where(self._position_of(stopped))} after {waited_s:.2f} s; soft reset")

    def stop_time_s(self, status: GrblStatus | None = None) -> float:
        """Longest wait for a feed hold to decelerate: 1.5 x v/a + 0.5 s, with v the faster of
        the reported and the configured feed (clamped to the max rates ``$110..``) and a the
        smallest acceleration ``$120..`` read at connect (a block's acceleration is at least
        that); ``max(timeout_s, 2 s)`` when the settings were not read.

        Examples
        --------
        >>> c = GrblController("loop://", feed_mm_min=1600)
        >>> c.settings = {110: 5000.0, 111: 5000.0, 112: 5000.0, 120: 10.0, 121: 10.0, 122: 10.0}
        >>> round(c.stop_time_s(), 2)  # 26.7 mm/s at 10 mm/s^2 takes 2.67 s
        4.5
        """
        accel = [a for a in axis_settings(self.settings, "acceleration", len(self.axes)) if a]
        if not accel:
            return max(self.timeout_s, 2.0)
        feed = max(self.feed_mm_min, (status.feed_mm_min or 0.0) if status else 0.0)
        rates = [r for r in axis_settings(self.settings, "max_rate", len(self.axes)) if r]
        if rates:
            feed = min(feed, max(rates))
        return 1.5 * (feed / 60.0) / min(accel) + 0.5

    def missing_axes(self, needed: str | Sequence[str]) -> list[str]:
        """The axes of ``needed`` that the controller lacks (upper case, in ``needed``'s order)."""
        return [a.upper() for a in needed if a.lower() not in self.axes]

    def take_events(self) -> list[tuple[str, str]]:
        """The events collected since the last call (for the run's event log)."""
        out, self.events = self.events, []
        return out

    def close(self) -> None:
        """Stop any motion still under way and close the port."""
        if self._serial is None:
            return
        self._stop_after_fault()
        try:
            self._serial.close()
        except Exception:  # noqa: BLE001
            pass
        self._serial = None

    def describe(self) -> dict[str, Any]:
        """Provenance: port, banner, build info, settings read back, streaming mode."""
        return {"driver": self.driver, "port": self.port, "baud": self.baud,
                "firmware": self.banner, "build_info": dict(self.build_info),
                "axes": list(self.axes), "rx_buffer_bytes": self.rx_buffer_bytes,
                "streaming": self.streaming, "feed_mm_min": self.feed_mm_min,
                "timeout_s": self.timeout_s, "homing": self.homing, "homed": self.homed,
                "unlocked_alarm": self.unlocked_alarm, "alarm_code": self.alarm_code,
                "bad_status_lines": self.bad_status_lines, "reports_inches": self._inches,
                "position_report": _report_kind(self.settings),
                "wco": dict(self._wco) if self._wco is not None else None,
                "settings": {f"${k}": v for k, v in sorted(self.settings.items())},
                "messages": list(self.messages)}

    def __enter__(self) -> GrblController:
        self.connect()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ------------------------------------------------------------------ serial primitives
    def _event(self, kind: str, message: str) -> None:
        self.events.append((kind, f"GRBL on {self.port}: {message}"))

    def _note_alarm(self, code: int) -> None:
        """Remember ``ALARM:code``; one after which the position may be lost is an event."""
        self.alarm_code = code
        if not self.codes.keeps_position(code):
            short = self.codes.alarm_message(code).split(": ")[0]
            self._event(EVENT_POSITION_LOST, f"{short}, the machine position may be lost "
                        f"(last command '{self.last_command}')")

    def _off_target(self, position: Mapping[str, float],
                    target: Mapping[str, float]) -> dict[str, float]:
        """Axes of ``target`` where ``position`` is off by more than the step resolution."""
        tolerance = self._tolerances()
        return {a: position[a] - v for a, v in target.items()
                if abs(position[a] - v) > tolerance[a]}

    def _buffers_empty(self, status: GrblStatus) -> bool:
        """Planner and receive buffer empty by ``Bf:``; ``True`` when it is not reported."""
        if status.rx_bytes_free is not None and status.rx_bytes_free < self.rx_buffer_bytes - 1:
            return False
        blocks = self.planner_blocks
        return not (blocks and status.planner_blocks_free is not None
                    and status.planner_blocks_free < blocks)

    def _account(self, ex: _Exchange, status: GrblStatus) -> None:
        """A lost ``ok``: Idle, buffers empty and lines unanswered for ``timeout_s``.

        Everything sent has then been executed; when the position matches where the sent
        lines lead, the unanswered lines are done (an event says so); otherwise fault."""
        if not ex.pending or status.state != "Idle" or not self._buffers_empty(status):
            ex.idle_since = None
            return
        if ex.idle_since is None:
            ex.idle_since = status.t_s
            return
        if status.t_s - ex.idle_since <= self.timeout_s:
            return
        oldest = ex.pending[0]
        position = self._position_of(status)
        n = len(ex.pending)
        if ex.commanded and not self._off_target(position, ex.commanded):
            self._event(EVENT_DEVICE, f"lost acknowledgement: {n} line(s) never answered 'ok' "
                        f"(oldest unanswered '{oldest}'); the controller was Idle at the commanded "
                        f"{_where(ex.commanded)} with empty buffers for {self.timeout_s:g} s, so "
                        "they count as done")
            ex.pending.clear()
            ex.idle_since = None
            return
        self._stop_after_fault()
        raise self._fault(f"'{oldest}' was never answered: Idle at {_where(position)} for "
                          f"{self.timeout_s:g} s with {n} line(s) unacknowledged")

    def _tolerant_status(self, line: str) -> GrblStatus | None:
        """Parse a status report; a garbled one is counted and skipped, up to MAX_BAD_STATUS
        in a row, then a fault that quotes it."""
        try:
            status = parse_status(line, self.axes, wco=self._wco, inches=self._inches)
        except ValueError as exc:
            self.bad_status_lines += 1
            self._bad_status_run += 1
            if self._bad_status_run > MAX_BAD_STATUS:
                raise self._fault(f"{self._bad_status_run} unparseable status reports in a row, "
                                  f"the last {line!r} ({exc})") from None
            return None
        self._bad_status_run = 0
        return status

    def _fault(self, what: str) -> DeviceFault:
        last = f" (last command '{self.last_command}')" if self.last_command else ""
        return DeviceFault(f"GRBL on {self.port}: {what}{last}")

    def _write(self, data: bytes) -> None:
        if self._serial is None:
            raise self._fault("port is not open")
        try:
            self._serial.write(data)
        except serial.SerialTimeoutException:
            raise self._fault(f"write timed out after {self.timeout_s:g} s") from None
        except (serial.SerialException, OSError) as exc:
            self._in_motion = False
            raise self._fault(f"serial line lost ({_reason(exc)})") from None

    def _readline(self, wait_s: float) -> str | None:
        """One complete line (without CR/LF) or ``None`` after ``wait_s``."""
        deadline = time.monotonic() + wait_s
        while True:
            newline = self._rxbuf.find(b"\n")
            if newline >= 0:
                raw = bytes(self._rxbuf[:newline])
                del self._rxbuf[: newline + 1]
                line = raw.decode("ascii", "replace").strip()
                if line:
                    return line
                continue
            if time.monotonic() >= deadline:
                return None
            try:
                assert self._serial is not None
                chunk = self._serial.read(max(1, self._serial.in_waiting))
            except (serial.SerialException, OSError, TypeError) as exc:
                # pyserial reports a vanished device as "readiness to read but no data"
                self._in_motion = False
                raise self._fault(f"serial line lost ({_reason(exc)})") from None
            if chunk:
                self._rxbuf.extend(chunk)

    def _await_banner(self, wait_s: float) -> str | None:
        deadline = time.monotonic() + wait_s
        while (left := deadline - time.monotonic()) > 0 and (line := self._readline(left)):
            if alarm := _ALARM.match(line):  # ALARM:3 comes just before the banner it causes
                self.alarm_code = int(alarm.group(1))
            if _BANNER.match(line):
                self._collect_startup_messages()
                return line
        return None

    def _collect_startup_messages(self) -> None:
        """Lines right after the banner: ``[MSG:'$H'|'$X' to unlock]``, ``ALARM:N``, startup
        blocks ``>G54:ok``."""
        while (line := self._readline(0.05)) is not None:
            self.messages.append(line)
            if match := _ALARM.match(line):
                self.alarm_code = int(match.group(1))

    # ------------------------------------------------------------------ exchanges
    def _may_send(self, ex: _Exchange, n_bytes: int) -> bool:
        if not ex.pending:
            return True
        if self.streaming == "send-response":
            return False
        in_buffer = sum(len(p) + 1 for p in ex.pending)  # each line and its newline
        return in_buffer + n_bytes <= self.rx_buffer_bytes - 1

    def _stream(self, lines: Sequence[str], *, poll: bool = False, motion: bool = False,
                silence_s: float | None = None) -> list[str]:
        """Send ``lines``, wait for every ``ok``; return the informational replies.

        While waiting, poll ``?`` when ``poll``; raise :class:`DeviceFault` on ``error:N``,
        ``ALARM:N``, an unexpected reset, silence longer than ``timeout_s``, or a lost line.
        """
        for line in lines:
            if len(line) > MAX_LINE_CHARS:
                raise self._fault(f"line longer than {MAX_LINE_CHARS} characters: '{line}'")
        ex = _Exchange(to_send=deque(lines))
        self._in_motion = motion
        last_heard = time.monotonic()
        next_poll = last_heard
        try:
            while ex.to_send or ex.pending:
                while ex.to_send and self._may_send(ex, len(ex.to_send[0]) + 1):
                    line = ex.to_send.popleft()
                    self._write(line.encode("ascii") + b"\n")
                    ex.pending.append(line)
                    ex.commanded.update(move_target(line) if line.startswith("G1 ") else {})
                    if line != SYNC_LINE:  # the move under way is what a fault report names
                        self.last_command = line
                now = time.monotonic()
                if poll and now >= next_poll:
                    self._write(STATUS_QUERY)
                    next_poll = now + self.poll_interval_s
                reply = self._readline(self.poll_interval_s if poll else 0.05)
                now = time.monotonic()
                if reply is None:
                    limit = self.timeout_s if silence_s is None else silence_s
                    if now - last_heard > limit:
                        self._stop_after_fault()
                        raise self._fault(f"no answer within {limit:g} s")
                    continue
                last_heard = now
                if reply == "ok":
                    ex.pending.popleft() if ex.pending else None
                    ex.idle_since = None
                elif match := _ERROR.match(reply):
                    failed = ex.pending.popleft() if ex.pending else self.last_command
                    queued = bool(ex.pending or ex.to_send)
                    self.last_command = failed
                    if queued or motion:
                        self._stop_after_fault()
                    raise self._fault(f"{self.codes.error_message(int(match.group(1)))} in reply "
                                      f"to '{failed}'")
                elif (status := self._dispatch(reply, ex)) is not None and poll:
                    self._account(ex, status)
        except KeyboardInterrupt:
            self.abort()
            raise
        return ex.replies

    def _dispatch(self, reply: str, ex: _Exchange | None) -> GrblStatus | None:
        """Handle a line that is not ``ok``/``error``: alarms, status, messages, banner."""
        if match := _ALARM.match(reply):
            self._in_motion = False  # Grbl has already halted
            code = int(match.group(1))
            self._note_alarm(code)
            raise self._fault(self.codes.alarm_message(code))
        if reply.startswith("<"):
            status = self._tolerant_status(reply)
            if status is None:
                return None
            if status.wco is not None:
                self._wco = status.wco
            self.last_status = status
            if self.on_status is not None:
                self.on_status(status)
            self._check_held(status)
            return status
        if _BANNER.match(reply):
            self._in_motion = False
            self._event(EVENT_POSITION_LOST, f"the controller reset unexpectedly ('{reply}') "
                        f"(last command '{self.last_command}')")
            raise self._fault(f"the controller reset unexpectedly ('{reply}'); position may be lost")
        if reply.startswith("[MSG:"):
            self.messages.append(reply)
        elif ex is not None:
            ex.replies.append(reply)
        return None

    def _check_held(self, status: GrblStatus) -> None:
        """A move held (feed hold button, safety door) longer than timeout_s is a fault:
        nobody is there to resume it and the run must not wait for ever."""
        if not self._in_motion or status.state not in ("Hold", "Door", "Sleep"):
            self._held_since = None
            return
        if self._held_since is None:
            self._held_since = status.t_s
        elif status.t_s - self._held_since > self.timeout_s:
            self._held_since = None
            state = status.raw[1:].split("|")[0]
            self._stop_after_fault()
            raise self._fault(f"held in state {state} for more than {self.timeout_s:g} s "
                              "(feed hold or safety door)")

    def _stop_after_fault(self) -> None:
        """Feed hold + soft reset when motion may still be queued; keeps the original fault."""
        if self._in_motion:
            self.abort()

    def _query_status(self) -> GrblStatus:
        """Ask ``?`` until a status report arrives."""
        deadline = time.monotonic() + self.timeout_s
        while time.monotonic() < deadline:
            self._write(STATUS_QUERY)
            inner = time.monotonic() + max(self.poll_interval_s * 5, 0.1)
            while time.monotonic() < inner:
                line = self._readline(inner - time.monotonic())
                if line is None:
                    break
                if line == "ok" or _ERROR.match(line):
                    continue  # a stray reply to a line from before (ignored, not ours)
                status = self._dispatch(line, None)
                if status is not None:
                    return status
        raise self._fault(f"no status report within {self.timeout_s:g} s")

    def _wait_idle(self) -> GrblStatus:
        """Poll until Idle; fault on Alarm, or when held (``Hold``/``Door``) beyond timeout_s."""
        self._in_motion = True
        try:
            while True:
                status = self._query_status()
                if status.state == "Idle":
                    self._in_motion = False
                    return status
                if status.state == "Alarm":
                    self._in_motion = False
                    raise self._fault("controller in Alarm state")
                time.sleep(self.poll_interval_s)
        except KeyboardInterrupt:
            self.abort()
            raise

    def _position_of(self, status: GrblStatus) -> dict[str, float]:
        if status.work is not None:
            return dict(status.work)
        if status.machine is not None:  # MPos and no WCO seen yet: offsets are zero after reset
            return dict(status.machine)
        raise self._fault(f"status report without a position: '{status.raw}'")

    def _prime_wco(self) -> None:
        """Grbl sends WCO in the first report after reset, then every 10th while idle."""
        for _ in range(12):
            if self._wco is not None or _report_kind(self.settings) == "WPos":
                return
            self._query_status()
        self._wco = {a: 0.0 for a in self.axes}

    def _read_build_info(self) -> None:
        for reply in self._stream(["$I"]):
            key, _, value = reply.strip("[]").partition(":")
            if key:
                self.build_info[key] = value
        parts = self.build_info.get("OPT", "").split(",")
        if len(parts) >= 2 and parts[1].strip().isdigit():
            self.planner_blocks = int(parts[1])
        if len(parts) >= 3 and parts[2].strip().isdigit() and self._rx_given is None:
            self.rx_buffer_bytes = int(parts[2])
        if "AXS" in self.build_info and self._axes_given is None:
            letters = self.build_info["AXS"].split(":")[-1]
            if letters.isalpha():
                self.axes = tuple(letters.lower())

    def _read_settings(self) -> None:
        for reply in self._stream(["$$"]):
            if match := _SETTING.match(reply):
                self.settings[int(match.group(1))] = float(match.group(2))
        self._inches = self.settings.get(setting_number("report_inches"), 0.0) == 1.0

    def _tolerances(self) -> dict[str, float]:
        """Half a step plus the report's 3-decimal rounding, per axis ($100.. steps/unit)."""
        steps = axis_settings(self.settings, "steps_per_unit", len(self.axes))
        return {axis: (0.5 / n if n else 0.005) + 0.0015 for axis, n in zip(self.axes, steps,
                                                                              strict=True)}


def probe_banner(port: str, *, baud: int = 115200, wait_s: float = 2.5) -> str | None:
    """Open ``port``, return the GRBL banner if one comes (after the reset on open, or after a
    soft reset), else ``None``. Sends nothing but Ctrl-X: no unlock, no motion."""
    c = GrblController(port, baud=baud, timeout_s=wait_s, boot_wait_s=wait_s)
    try:
        c._serial = serial.serial_for_url(port, baudrate=baud, timeout=0.005, write_timeout=wait_s)
        return c._banner()
    except (serial.SerialException, OSError, ValueError, DeviceFault):
        return None
    finally:
        c.close()


def _has_position(status: GrblStatus | None) -> bool:
    return status is not None and (status.work is not None or status.machine is not None)


def _where(position: Mapping[str, float]) -> str:
    """``X-35.100 Y0.000`` (work coordinates, for events and messages)."""
    return " ".join(f"{a.upper()}{v:.3f}" for a, v in position.items())


def _report_kind(settings: Mapping[int, float]) -> str:
    mask = settings.get(setting_number("status_report"), 1)  # Grbl's default reports MPos
    return "MPos" if int(mask) & 1 else "WPos"


def _reason(exc: BaseException) -> str:
    """A short reason from pyserial's nested ``[Errno N] could not open port X: [Errno N] ...``."""
    text = (str(exc).strip() or type(exc).__name__).splitlines()[0]
    if "exclusively lock" in text:
        return "in use by another program (a sender, a serial monitor, another run)"
    errors = re.findall(r"\[Errno (\d+)\] ([^:\[]+)", text)
    if not errors:
        return text
    errno_text, reason = errors[-1]
    reason = reason.strip()
    if errno_text == "13":
        reason += " (on Linux: add your user to the 'dialout' group, then log in again)"
    return reason
