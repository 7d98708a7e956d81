"""A GRBL 1.1 / grblHAL emulator on a pseudo-terminal, for tests.

The driver opens the pty's slave path through pyserial exactly as it opens ``/dev/ttyUSB0``.
What is emulated, after Grbl 1.1's protocol:

- reset on open (an Arduino resets when DTR rises): the banner ``Grbl 1.1h ['$' for help]``
  is sent when the slave side is opened (detected by the pty master's hang-up flag clearing),
  or only on Ctrl-X with ``reset_on_open=False`` (native USB boards, telnet);
- the 127-character receive ring: characters beyond it are dropped, as the serial interrupt
  drops them, which corrupts lines (``rx_overflows`` counts them; ``rx_peak`` is the fill peak);
- realtime characters ``?`` ``!`` ``~`` Ctrl-X picked out of the stream on arrival;
- a 15-block planner: a motion line waits (its ``ok`` too) while the planner is full, and the
  lines behind it wait in the receive ring;
- motion at the feed rate (mm/min; degrees count as mm, as in Grbl) clamped to the max rate,
  scaled in time by ``time_scale`` so tests stay fast; a feed hold ``!`` decelerates at the
  configured acceleration (``acceleration_mm_s2``, reported as ``$120..``): ``Hold:1`` while
  slowing down over v^2/2a, then ``Hold:0``; a soft reset during ``Hold:1`` (or while running)
  raises ``ALARM:3`` (reset during motion) and locks the controller, after a completed hold it
  keeps the position, as Grbl does; ``~`` resumes from where the hold stopped; ``G4 P0`` answers ``ok`` only when the
  planner is empty; status reports ``<Run|MPos:..|Bf:..|FS:..|WCO:..>`` mid-move with the
  interpolated position, WCO in the first report and then every 10th (Idle) / 30th (busy);
  ``$10=0`` reports ``WPos`` instead of ``MPos``;
- ``$I`` ``$$`` ``$X`` ``$H`` ``$G`` ``$#``, ``G0 G1 G4 G17 G20 G21 G53 G54 G90 G91 G94``, M0/M2/M30;
  ``error:N`` for unknown words (20), bad numbers (2), modal conflicts (21), undefined feed (22),
  long lines (11), G-code in Alarm (9), ``$`` commands while moving (8), ``$H`` without
  ``$22=1`` (5); soft limits (``ALARM:2``), starting locked with ``$22=1``;
- injected faults (:class:`Fault`): ``error`` (reply ``error:N`` to a line), ``alarm`` (hard
  limit ``ALARM:N`` part-way through a move), ``mute`` (stop answering anything), ``disconnect``
  (close the pty part-way through a move, like a pulled USB cable), ``reset`` (an unexpected
  reboot part-way through a move), ``drop-ok`` (a lossy line: the ``ok`` of that line never
  reaches the host, the line itself is executed), ``swallow`` (the line is lost on the way in
  and its ``error`` reply on the way back: neither executed nor answered), ``garble`` (the next ``code`` status reports
  lose a character, as line noise does);
- ``startup_alarm``: a controller that announces ``ALARM:N`` after its banner and starts locked
  (an alarm carried over a reset, e.g. an E-stop or a limit switch still engaged);
- Grbl 1.1 (3 axes, ``XYZ``) or grblHAL with its ``[AXS:..]`` axes (any of ``XYZABC``).

Use it as a context manager in a thread (``with GrblEmulator() as emu: emu.port``), or as a
helper process: ``python tests/grbl_emulator.py --axes XYZABC --fault disconnect@3`` prints the
slave path on its first stdout line and serves until the connection is lost or it is killed.
"""

from __future__ import annotations

import argparse
import math
import os
import re
import select
import sys
import threading
import time
import tty
from collections import deque
from dataclasses import dataclass, field

from seeprobe.devices.grbl_codes import default_settings, setting_number, settings_report

RX_RING = 127  # Grbl's 128-byte ring buffer holds 127 characters
PLANNER_BLOCKS = 15
LINE_BUFFER = 80
_WORD = re.compile(r"([A-Z])([-+]?(?:\d+\.?\d*|\.\d+))?")


@dataclass
class Fault:
    """A fault to inject.

    kind : ``error`` | ``alarm`` | ``mute`` | ``disconnect`` | ``reset`` | ``drop-ok`` |
           ``swallow`` | ``garble``
    on_move : the n-th motion line (1-based, counted since the emulator started) it hits;
    on_line : or a substring of the line it hits (first match);
    code : the error/alarm number (``error`` default 20, ``alarm`` default 1), or for ``garble``
           how many status reports are garbled (default 1);
    at_fraction : for alarm/disconnect/reset, how far through the move it happens.
    """

    kind: str
    on_move: int | None = None
    on_line: str | None = None
    code: int | None = None
    at_fraction: float = 0.5
    fired: bool = False

    @classmethod
    def parse(cls, text: str) -> Fault:
        """``KIND@N`` (n-th move), ``KIND@N:CODE``, ``KIND~SUBSTRING``."""
        if "~" in text:
            kind, on_line = text.split("~", 1)
            return cls(kind=kind, on_line=on_line)
        kind, _, rest = text.partition("@")
        move, _, code = rest.partition(":")
        return cls(kind=kind, on_move=int(move) if move else 1, code=int(code) if code else None)


@dataclass
class _Block:
    start: dict[str, float]
    target: dict[str, float]
    feed: float
    duration_s: float  # emulated seconds
    t_begin: float | None = None  # emulated clock when it started
    fault: Fault | None = None
    g4_sync: bool = False  # a G4 P0 waiting for the planner to empty


@dataclass
class GrblEmulator:
    """A GRBL controller on a pty; see the module docstring."""

    axes: str = "XYZ"
    variant: str = "grbl"  # "grbl" (1.1h), "grblhal", or "grbl0.9" (only its banner)
    time_scale: float = 20.0  # emulated seconds per real second
    reset_on_open: bool = True
    homing_enabled: bool = False  # $22; Grbl then starts in Alarm until $H or $X
    start_locked: bool | None = None  # default: homing_enabled
    report_wpos: bool = False  # $10=0
    report_buffer: bool = True  # $10 bit 1: Bf: in the status reports
    wco: dict[str, float] = field(default_factory=dict)
    soft_limits: dict[str, tuple[float, float]] | None = None
    steps_per_mm: float = 800.0
    max_rate_mm_min: float = 5000.0
    faults: list[Fault] = field(default_factory=list)
    boot_delay_s: float = 0.0
    acceleration_mm_s2: float = 10.0  # $120.. (Grbl's default); the feed hold decelerates at it
    startup_alarm: int | None = None  # announce ALARM:N after the banner and start locked
    reply_latency_s: float = 0.0  # delay of every answer (FTDI's default latency timer: 16 ms)

    def __post_init__(self) -> None:
        self.axes = self.axes.upper()
        self.position = {a: 0.0 for a in self.axes}  # machine position
        self.wco = {a: float(self.wco.get(a, self.wco.get(a.lower(), 0.0))) for a in self.axes}
        if self.start_locked is None:
            self.start_locked = self.homing_enabled
        self.state = "Alarm" if self.start_locked else "Idle"
        self.hold = False
        self.hold_started: float | None = None
        self._hold_from = 0.0  # fraction of planner[0] done when the hold began
        self._hold_speed = 0.0  # mm/s (emulated) when the hold began
        self._drop_ok = False
        self.oks_dropped = 0
        self._garble_left = 0
        self.garbled_reports = 0
        self.alarm_code: int | None = None
        self.critical = False  # hard/soft limit: everything but reset and '?' refused
        self.muted = False
        self.absolute = True
        self.feed: float | None = None
        self.motion_mode = 0
        self.rx = bytearray()
        self.rx_peak = 0
        self.rx_overflows = 0
        self.moves_received = 0
        self.lines: list[str] = []  # every line received, for assertions
        self.status_reports = 0
        self.idle_reports: list[dict[str, float]] = []  # work positions of the Idle reports
        self.resets = 0
        self.planner: deque[_Block] = deque()
        self._waiting_line: str | None = None
        self._out = bytearray()
        self._delayed: deque[tuple[float, bytes]] = deque()
        self._wco_counter = 0
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.connected = False
        self.closed = False
        self._emu_t0 = time.monotonic()
        self.master, slave = os.openpty()
        tty.setraw(slave)
        self.port = os.ttyname(slave)
        os.close(slave)  # nobody holds the slave: an open() by the driver is then visible

    # -------------------------------------------------------------- clock and geometry
    def now(self) -> float:
        """Emulated seconds."""
        return (time.monotonic() - self._emu_t0) * self.time_scale

    def _interpolated(self, block: _Block, t: float) -> dict[str, float]:
        assert block.t_begin is not None
        f = 1.0 if block.duration_s <= 0 else min(1.0, max(0.0, (t - block.t_begin) / block.duration_s))
        return {a: block.start[a] + f * (block.target[a] - block.start[a]) for a in self.axes}

    def _quantised(self, pos: dict[str, float]) -> dict[str, float]:
        return {a: round(v * self.steps_per_mm) / self.steps_per_mm for a, v in pos.items()}

    def _block_length(self, block: _Block) -> float:
        return math.sqrt(sum((block.target[a] - block.start[a]) ** 2 for a in self.axes))

    def _hold_progress(self) -> tuple[float, bool, float]:
        """(fraction of planner[0] reached, hold complete, speed in mm/s) while held: the axis
        decelerates from the block's speed at ``acceleration_mm_s2`` (within the block)."""
        block = self.planner[0]
        length = self._block_length(block)
        v, a = self._hold_speed, self.acceleration_mm_s2
        remaining = (1.0 - self._hold_from) * length
        stop_mm = min(v * v / (2 * a), remaining)
        stop_s = (v - math.sqrt(max(v * v - 2 * a * stop_mm, 0.0))) / a if v > 0 else 0.0
        tau = min(max(self.now() - (self.hold_started or 0.0), 0.0), stop_s)
        done_mm = v * tau - 0.5 * a * tau * tau
        fraction = self._hold_from + (done_mm / length if length > 0 else 0.0)
        return min(fraction, 1.0), tau >= stop_s, max(v - a * tau, 0.0)

    def hold_complete(self) -> bool:
        return self.hold and (not self.planner or self._hold_progress()[1])

    def current_position(self) -> dict[str, float]:
        if self.planner and self.planner[0].t_begin is not None and not self.planner[0].g4_sync:
            if self.hold:
                block = self.planner[0]
                f = self._hold_progress()[0]
                pos = {a: block.start[a] + f * (block.target[a] - block.start[a]) for a in self.axes}
                return self._quantised(pos)
            return self._quantised(self._interpolated(self.planner[0], self.now()))
        return self._quantised(self.position)

    def _ok(self) -> None:
        if self._drop_ok:  # lost on the line: the controller did send it
            self._drop_ok = False
            self.oks_dropped += 1
            return
        self._send("ok")

    # -------------------------------------------------------------- output
    def _send(self, text: str) -> None:
        if not self.muted:
            self._out.extend(text.encode("ascii") + b"\r\n")

    def _flush(self) -> None:
        if self._out and self.reply_latency_s > 0:  # a USB-serial bridge's latency timer
            self._delayed.append((time.monotonic() + self.reply_latency_s, bytes(self._out)))
            self._out.clear()
        data = bytearray()
        while self._delayed and self._delayed[0][0] <= time.monotonic():
            data.extend(self._delayed.popleft()[1])
        data.extend(self._out)
        self._out.clear()
        if data and self.connected and not self.closed:
            try:
                n = os.write(self.master, bytes(data))
                if n < len(data):
                    self._out.extend(data[n:])
            except OSError:
                pass

    def _banner(self) -> None:
        if self.variant == "grblhal":
            name = "GrblHAL 1.1f ['$' or '$HELP' for help]"
        elif self.variant == "grbl0.9":
            name = "Grbl 0.9j ['$' for help]"
        else:
            name = "Grbl 1.1h ['$' for help]"
        self._out.extend(b"\r\n")
        self._send(name)
        if self.startup_alarm is not None and self.state == "Alarm":
            self._send(f"ALARM:{self.startup_alarm}")
        if self.state == "Alarm":
            self._send("[MSG:'$H'|'$X' to unlock]")

    def _clear_motion(self) -> None:
        self.planner.clear()
        self._waiting_line = None
        self.rx.clear()
        self.hold = self.critical = False
        self.hold_started = None
        self.absolute, self.feed, self._wco_counter = True, None, 0

    def _soft_reset(self) -> None:
        """Ctrl-X: position kept unless reset while moving (then ALARM:3, position not trusted)."""
        self.resets += 1
        moving = bool(self.planner) and not self.hold_complete() and self.state != "Alarm"
        self.position = self.current_position()
        self._clear_motion()
        if moving:
            self.state, self.alarm_code = "Alarm", 3
            self._send("ALARM:3")
        self._banner()

    def _power_up(self) -> None:
        """Hard reset (DTR on open, a brown-out): Grbl has no encoders, the position is 0 again,
        and with homing enabled it starts in Alarm."""
        self.resets += 1
        self.position = {a: 0.0 for a in self.axes}
        self._clear_motion()
        locked = self.homing_enabled or self.start_locked or self.startup_alarm is not None
        self.state = "Alarm" if locked else "Idle"
        self._banner()

    # -------------------------------------------------------------- status
    def _status(self) -> str:
        self.status_reports += 1
        pos = self.current_position()
        state = self.state
        if self.hold:
            state = "Hold:0" if self.hold_complete() else "Hold:1"
        elif self.planner and self.state not in ("Alarm", "Home"):
            state = "Run"
        if self.report_wpos:
            values, key = {a: pos[a] - self.wco[a] for a in self.axes}, "WPos"
        else:
            values, key = pos, "MPos"
        fields = [state, f"{key}:" + ",".join(f"{values[a]:.3f}" for a in self.axes)]
        if state == "Idle":  # what a driver may record as the motor values
            self.idle_reports.append({a.lower(): round(pos[a], 3) - self.wco[a] for a in self.axes})
        if self.report_buffer:  # $10 bit 1
            fields.append(f"Bf:{PLANNER_BLOCKS - len(self.planner)},{RX_RING + 1 - len(self.rx)}")
        feed = self.planner[0].feed if (self.planner and state == "Run") else 0
        if state == "Hold:1":
            feed = self._hold_progress()[2] * 60.0
        fields.append(f"FS:{feed:g},0")
        if self._wco_counter == 0:
            fields.append("WCO:" + ",".join(f"{self.wco[a]:.3f}" for a in self.axes))
            self._wco_counter = 29 if state in ("Run", "Hold:0", "Hold:1", "Home") else 9
        else:
            self._wco_counter -= 1
        report = "<" + "|".join(fields) + ">"
        if self._garble_left > 0:  # line noise ate a character: "1.000,0.000" -> "1.0000.000"
            self._garble_left -= 1
            self.garbled_reports += 1
            report = report.replace(",", "", 1)
        return report

    # -------------------------------------------------------------- input
    def _receive(self, data: bytes) -> None:
        for byte in data:
            ch = bytes([byte])
            if ch == b"?":
                if not self.muted:
                    self._send(self._status())
            elif ch == b"!":
                if self.planner and not self.hold and self.state not in ("Alarm",):
                    self._advance()  # where the axes are now
                    block = self.planner[0] if self.planner else None
                    if block is not None and block.t_begin is not None:
                        t = self.now()
                        self._hold_from = (1.0 if block.duration_s <= 0 else
                                           min(1.0, (t - block.t_begin) / block.duration_s))
                        self._hold_speed = block.feed / 60.0
                        self.hold, self.hold_started = True, t
            elif ch == b"~":
                if self.hold:
                    block = self.planner[0] if self.planner else None
                    if block is not None:  # go on from where the deceleration stopped
                        block.t_begin = self.now() - self._hold_progress()[0] * block.duration_s
                    self.hold, self.hold_started = False, None
            elif ch == b"\x18":
                self._soft_reset()
            elif len(self.rx) >= RX_RING:
                self.rx_overflows += 1  # the ISR drops it
            else:
                self.rx.append(byte)
                self.rx_peak = max(self.rx_peak, len(self.rx))

    def _next_line(self) -> str | None:
        newline = self.rx.find(b"\n")
        if newline < 0:
            return None
        raw = bytes(self.rx[:newline])
        del self.rx[: newline + 1]
        return raw.decode("ascii", "replace").strip().upper()

    # -------------------------------------------------------------- line execution
    def _fault_for(self, line: str, is_move: bool) -> Fault | None:
        for fault in self.faults:
            if fault.fired:
                continue
            if fault.on_line is not None and fault.on_line.upper() in line:
                return fault
            if fault.on_line is None and is_move and fault.on_move == self.moves_received:
                return fault
        return None

    def _execute(self, line: str) -> bool:
        """Run one line; False when it must wait (planner full, G4 sync)."""
        if self.critical:
            return True  # swallowed until reset, as Grbl blocks after a critical alarm
        text = re.sub(r"\(.*?\)|;.*$", "", line).replace(" ", "")
        if not text:
            self._ok()
            return True
        if len(line) > LINE_BUFFER:
            self._send("error:11")
            return True
        if text.startswith("$"):
            return self._system(text)
        return self._gcode(line, text)

    def _system(self, text: str) -> bool:
        busy = bool(self.planner)
        if text == "$X":
            if self.state == "Alarm":
                self.state = "Idle"
                self._send("[MSG:Caution: Unlocked]")
            self._ok()
        elif text == "$H":
            if not self.homing_enabled:
                self._send("error:5")
            elif busy:
                self._send("error:8")
            else:
                self.state = "Home"
                start = dict(self.position)
                self.planner.append(_Block(start, {a: 0.0 for a in self.axes}, 600.0, 2.0))
                self.planner[0].t_begin = self.now()
                return True  # ok is sent when homing completes
        elif text == "$$":
            if busy:
                self._send("error:8")
                return True
            settings = default_settings(len(self.axes))
            settings[setting_number("status_report")] = ((0 if self.report_wpos else 1)
                                                         | (2 if self.report_buffer else 0))
            settings[setting_number("soft_limits")] = int(self.soft_limits is not None)
            settings[setting_number("homing_cycle")] = int(self.homing_enabled)
            for i in range(len(self.axes)):
                settings[setting_number("steps_per_unit", i)] = self.steps_per_mm
                settings[setting_number("max_rate", i)] = self.max_rate_mm_min
                settings[setting_number("acceleration", i)] = self.acceleration_mm_s2
            for line in settings_report(settings):
                self._send(line)
            self._ok()
        elif text == "$I":
            if self.variant == "grblhal":
                self._send("[VER:1.1f.20240101:]")
                # the emulated buffers (a real grblHAL has larger ones: 35 blocks, 1024 bytes)
                self._send(f"[OPT:VNMSL,{PLANNER_BLOCKS},{RX_RING + 1},{len(self.axes)},0]")
                self._send(f"[AXS:{len(self.axes)}:{self.axes}]")
                self._send("[FIRMWARE:grblHAL]")
            else:
                self._send("[VER:1.1h.20190825:]")
                self._send(f"[OPT:V,{PLANNER_BLOCKS},{RX_RING + 1}]")
            self._ok()
        elif text == "$G":
            distance = "G90" if self.absolute else "G91"
            self._send(f"[GC:G{self.motion_mode} G54 G17 G21 {distance} G94 M5 M9 T0 F{self.feed or 0:g} S0]")
            self._ok()
        elif text == "$#":
            self._send("[G54:" + ",".join(f"{self.wco[a]:.3f}" for a in self.axes) + "]")
            self._send("[G92:" + ",".join("0.000" for _ in self.axes) + "]")
            self._send("[TLO:0.000]")
            self._ok()
        else:
            self._send("error:3")
        return True

    def _gcode(self, line: str, text: str) -> bool:
        words = []
        pos = 0
        while pos < len(text):
            match = _WORD.match(text, pos)
            if not match or match.end() == pos:
                self._send("error:1" if not text[pos].isalpha() else "error:2")
                return True
            if match.group(2) is None:
                self._send("error:2")
                return True
            words.append((match.group(1), float(match.group(2))))
            pos = match.end()
        modal_motion = None
        g_seen: set[str] = set()
        target: dict[str, float] = {}
        feed = None
        dwell = None
        machine_coords = False
        absolute = self.absolute
        for letter, value in words:
            if letter == "G":
                code = f"{value:g}"
                group = {"0": "m", "1": "m", "4": "n", "53": "n", "90": "d", "91": "d", "17": "p",
                         "20": "u", "21": "u", "54": "c", "94": "f"}.get(code)
                if group is None:
                    self._send("error:20")
                    return True
                if group in g_seen:
                    self._send("error:21")
                    return True
                g_seen.add(group)
                if code in ("0", "1"):
                    modal_motion = int(value)
                elif code == "4":
                    dwell = True
                elif code == "53":
                    machine_coords = True
                elif code in ("90", "91"):
                    absolute = code == "90"
            elif letter == "M":
                if f"{value:g}" not in ("0", "2", "30", "5", "9"):
                    self._send("error:20")
                    return True
            elif letter == "F":
                if value <= 0:
                    self._send("error:4")
                    return True
                feed = value
            elif letter == "P":
                if not dwell:
                    self._send("error:36")
                    return True
                dwell = value
            elif letter in self.axes:
                if letter in target:
                    self._send("error:25")
                    return True
                target[letter] = value
            else:
                self._send("error:20")
                return True
        if self.state == "Alarm" and (target or modal_motion is not None):
            self._send("error:9")
            return True
        if dwell is True:
            self._send("error:28")
            return True
        if dwell is not None:
            if self.planner:  # G4 waits for the planner to empty (buffer synchronise)
                return False
            self._ok()
            return True
        self.absolute = absolute
        if feed is not None:
            self.feed = feed
        if modal_motion is not None:
            self.motion_mode = modal_motion
        if not target:
            self._ok()
            return True
        if len(self.planner) >= PLANNER_BLOCKS:
            return False  # wait for room, the ok waits too
        self.moves_received += 1
        fault = self._fault_for(line, is_move=True)
        if self.motion_mode == 1 and self.feed is None:
            self._send("error:22")
            return True
        if fault is not None and fault.kind in ("drop-ok", "garble"):
            fault.fired = True
            self._arm(fault)
            fault = None
        if fault is not None and fault.kind in ("error", "mute", "swallow"):
            fault.fired = True
            if fault.kind == "swallow":
                return True
            if fault.kind == "mute":
                self.muted = True
                return True
            self._send(f"error:{fault.code or 20}")
            return True
        start = dict(self.planner[-1].target) if self.planner else dict(self.position)
        end = dict(start)
        for axis, value in target.items():
            if machine_coords:
                end[axis] = value
            elif absolute:
                end[axis] = value + self.wco[axis]
            else:
                end[axis] = start[axis] + value
        if self.soft_limits:
            for axis, (lo, hi) in self.soft_limits.items():
                if not lo <= end[axis.upper()] <= hi:
                    self._alarm(2)
                    return True
        rate = self.max_rate_mm_min if self.motion_mode == 0 else min(self.feed or 0.0, self.max_rate_mm_min)
        distance = math.sqrt(sum((end[a] - start[a]) ** 2 for a in self.axes))
        block = _Block(start, end, rate, distance / rate * 60.0 if rate else 0.0)
        if fault is not None:
            fault.fired = True
            block.fault = fault
        self.planner.append(block)
        self._ok()
        return True

    def _arm(self, fault: Fault) -> None:
        """Faults that alter what goes back: drop this line's ok, garble the next reports."""
        if fault.kind == "drop-ok":
            self._drop_ok = True
        elif fault.kind == "garble":
            self._garble_left = fault.code or 1

    def _alarm(self, code: int) -> None:
        self.alarm_code = code
        self.position = self.current_position()
        self.planner.clear()
        self.state = "Alarm"
        self.critical = True
        self.hold = False
        self._send(f"ALARM:{code}")
        self._send("[MSG:Reset to continue]")

    # -------------------------------------------------------------- motion
    def _advance(self) -> None:
        if self.hold:
            return
        while self.planner:
            block = self.planner[0]
            t = self.now()
            if block.t_begin is None:
                block.t_begin = t
            if block.fault is not None:
                f = block.fault.at_fraction
                if block.duration_s <= 0 or (t - block.t_begin) >= f * block.duration_s:
                    kind = block.fault.kind
                    block.t_begin = t - f * block.duration_s
                    block.fault = None
                    if kind == "alarm":
                        self._alarm(1)
                        return
                    if kind == "disconnect":
                        self.close()
                        return
                    if kind == "reset":
                        self._power_up()
                        return
            if t - block.t_begin < block.duration_s:
                return
            self.position = dict(block.target)
            self.planner.popleft()
            if self.state == "Home":
                self.state = "Idle"
                self._ok()
            if self.planner and self.planner[0].t_begin is None:
                self.planner[0].t_begin = block.t_begin + block.duration_s

    def _process_lines(self) -> None:
        while not self.closed:
            if self._waiting_line is None:
                if self.state == "Home":
                    return
                line = self._next_line()
                if line is None:
                    return
                self.lines.append(line)
                fault = self._fault_for(line, is_move=False) if not _is_move(line) else None
                if fault is not None and fault.on_line is not None:
                    fault.fired = True
                    self._arm(fault)
                    if fault.kind == "mute":
                        self.muted = True
                        continue
                    if fault.kind == "swallow":
                        continue
                    if fault.kind == "error":
                        self._send(f"error:{fault.code or 20}")
                        continue
                self._waiting_line = line
            if not self._execute(self._waiting_line):
                return
            self._waiting_line = None

    # -------------------------------------------------------------- serving
    def serve(self) -> None:
        """The emulator loop (runs until :meth:`close`)."""
        poller = select.poll()
        poller.register(self.master, select.POLLIN | select.POLLHUP)
        while not self._stop.is_set() and not self.closed:
            events = poller.poll(3)
            hup = any(ev & select.POLLHUP for _, ev in events)
            if hup:
                if self.connected:  # the driver closed the port
                    self.connected = False
                time.sleep(0.002)
                continue
            if not self.connected:
                self.connected = True
                if self.reset_on_open:
                    if self.boot_delay_s:
                        time.sleep(self.boot_delay_s)
                    self._out.clear()
                    self._power_up()
            if any(ev & select.POLLIN for _, ev in events):
                try:
                    data = os.read(self.master, 4096)
                except OSError:
                    data = b""
                self._receive(data)
            self._advance()
            self._process_lines()
            self._advance()
            self._flush()

    def start(self) -> GrblEmulator:
        self._thread = threading.Thread(target=self.serve, name="grbl-emulator", daemon=True)
        self._thread.start()
        return self

    def close(self) -> None:
        """Drop the line (the controller is gone: power loss, cable pulled)."""
        if not self.closed:
            self.closed = True
            try:
                os.close(self.master)
            except OSError:
                pass

    def stop(self) -> None:
        self._stop.set()
        self.close()
        if self._thread is not None and self._thread is not threading.current_thread():
            self._thread.join(timeout=2)

    def __enter__(self) -> GrblEmulator:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def machine_position(self) -> dict[str, float]:
        return self.current_position()


def _is_move(line: str) -> bool:
    text = re.sub(r"\(.*?\)|;.*$", "", line).replace(" ", "")
    return not text.startswith("$") and bool(re.search(r"[XYZABCUVW][-+.\d]", text))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--axes", default="XYZ")
    parser.add_argument("--variant", choices=("grbl", "grblhal"), default="grbl")
    parser.add_argument("--time-scale", type=float, default=20.0)
    parser.add_argument("--no-reset-on-open", action="store_true")
    parser.add_argument("--homing", action="store_true", help="$22=1 (starts in Alarm)")
    parser.add_argument("--wpos", action="store_true", help="$10=0: report WPos")
    parser.add_argument("--wco", default="", help="work offsets, e.g. X=1,Y=2")
    parser.add_argument("--acceleration", type=float, default=10.0, help="$120.. in mm/s^2")
    parser.add_argument("--fault", action="append", default=[],
                        help="KIND@N[:CODE] on the n-th move or KIND~TEXT on a line; "
                             "KIND: error, alarm, mute, disconnect, reset, drop-ok, swallow, garble")
    args = parser.parse_args(argv)
    wco = {k.upper(): float(v) for k, v in (item.split("=") for item in args.wco.split(",") if item)}
    emu = GrblEmulator(axes=args.axes, variant=args.variant, time_scale=args.time_scale,
                       reset_on_open=not args.no_reset_on_open, homing_enabled=args.homing,
                       report_wpos=args.wpos, wco=wco, faults=[Fault.parse(f) for f in args.fault],
                       acceleration_mm_s2=args.acceleration)
    print(emu.port, flush=True)
    try:
        emu.serve()
    except KeyboardInterrupt:
        pass
    finally:
        emu.stop()
    return 0


if __name__ == "__main__":
    sys.exit(main())
