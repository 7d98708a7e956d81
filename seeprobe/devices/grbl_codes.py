# ruff: noqa: E501  (the tables keep one code per line, as the firmware lists them)
"""GRBL 1.1 and grblHAL ``error:N`` and ``ALARM:N`` tables, one per firmware, and the ``$N``
settings the driver reads, as data (declared once: the driver and the test emulator use them).

A code means different things on different firmware (``ALARM:10`` is a dual-axis homing
failure on Grbl 1.1h and an E-stop on grblHAL), so the driver looks codes up in the table of
the firmware that answered (:func:`firmware_codes` from the start-up banner).

Sources: Grbl 1.1h (gnea/grbl) ``doc/csv/error_codes_en_US.csv``, ``alarm_codes_en_US.csv``
and ``grbl/system.h`` (``EXEC_ALARM_HOMING_FAIL_DUAL_APPROACH`` = 10); grblHAL/core
``errors.h``/``errors.c`` (``status_code_t`` up to ``Status_AuxiliaryPortUnusable`` = 86, and
``Status_UserException`` = 253) and ``alarms.h``/``alarms.c`` (``alarm_code_t`` up to
``Alarm_NVS_Failed`` = 21; "15 equals legacy Grbl code 10"). Newer grblHAL builds may add codes:
an unknown code is reported with its number and "not in the grblHAL table".

Settings: Grbl 1.1h ``doc/csv/setting_codes_en_US.csv`` (numbers, units) and ``defaults.h``
(``DEFAULTS_GENERIC``); grblHAL keeps these numbers. Grbl prints integer settings bare and
the others with three decimals (``report.c``).

Whether an alarm keeps the machine position is data too (``keeps_position``): only the codes
the firmware documents as "Machine position retained" (soft limit) or that stop before any
motion (grblHAL's spindle-at-speed timeout) keep it; after any other alarm the position may
be lost and the driver requires homing or an operator's confirmation.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

#: Grbl 1.1h ``error:N`` -> (short name, description); 18 and 19 are not used by Grbl 1.1.
GRBL_1_1_ERRORS: dict[int, tuple[str, str]] = {
    1: ("Expected command letter", "G-code words consist of a letter and a value. Letter was not found."),
    2: ("Bad number format", "Missing the expected G-code word value or numeric value format is not valid."),
    3: ("Invalid statement", "Grbl '$' system command was not recognized or supported."),
    4: ("Value < 0", "Negative value received for an expected positive value."),
    5: ("Setting disabled", "Homing cycle failure. Homing is not enabled via settings."),
    6: ("Value < 3 usec", "Minimum step pulse time must be greater than 3usec."),
    7: ("EEPROM read fail. Using defaults", "An EEPROM read failed. Auto-restoring affected EEPROM to default values."),
    8: ("Not idle", "Grbl '$' command cannot be used unless Grbl is IDLE. Ensures smooth operation during a job."),
    9: ("G-code lock", "G-code commands are locked out during alarm or jog state."),
    10: ("Homing not enabled", "Soft limits cannot be enabled without homing also enabled."),
    11: ("Line overflow", "Max characters per line exceeded. Received command line was not executed."),
    12: ("Step rate > 30kHz", "Grbl '$' setting value cause the step rate to exceed the maximum supported."),
    13: ("Check Door", "Safety door detected as opened and door state initiated."),
    14: ("Line length exceeded", "Build info or startup line exceeded EEPROM line length limit. Line not stored."),
    15: ("Travel exceeded", "Jog target exceeds machine travel. Jog command has been ignored."),
    16: ("Invalid jog command", "Jog command has no '=' or contains prohibited g-code."),
    17: ("Setting disabled", "Laser mode requires PWM output."),
    20: ("Unsupported command", "Unsupported or invalid g-code command found in block."),
    21: ("Modal group violation", "More than one g-code command from same modal group found in block."),
    22: ("Undefined feed rate", "Feed rate has not yet been set or is undefined."),
    23: ("Invalid gcode ID:23", "G-code command in block requires an integer value."),
    24: ("Invalid gcode ID:24", "More than one g-code command that requires axis words found in block."),
    25: ("Invalid gcode ID:25", "Repeated g-code word found in block."),
    26: ("Invalid gcode ID:26", "No axis words found in block for g-code command or current modal state which requires them."),
    27: ("Invalid gcode ID:27", "Line number value is invalid."),
    28: ("Invalid gcode ID:28", "G-code command is missing a required value word."),
    29: ("Invalid gcode ID:29", "G59.x work coordinate systems are not supported."),
    30: ("Invalid gcode ID:30", "G53 only allowed with G0 and G1 motion modes."),
    31: ("Invalid gcode ID:31", "Axis words found in block when no command or current modal state uses them."),
    32: ("Invalid gcode ID:32", "G2 and G3 arcs require at least one in-plane axis word."),
    33: ("Invalid gcode ID:33", "Motion command target is invalid."),
    34: ("Invalid gcode ID:34", "Arc radius value is invalid."),
    35: ("Invalid gcode ID:35", "G2 and G3 arcs require at least one in-plane offset word."),
    36: ("Invalid gcode ID:36", "Unused value words found in block."),
    37: ("Invalid gcode ID:37", "G43.1 dynamic tool length offset is not assigned to configured tool length axis."),
    38: ("Invalid gcode ID:38", "Tool number greater than max supported value."),
}

#: Grbl 1.1h ``ALARM:N`` -> (short name, description).
GRBL_1_1_ALARMS: dict[int, tuple[str, str]] = {
    1: ("Hard limit", "Hard limit has been triggered. Machine position is likely lost due to sudden halt. Re-homing is highly recommended."),
    2: ("Soft limit", "Soft limit alarm. G-code motion target exceeds machine travel. Machine position retained. Alarm may be safely unlocked."),
    3: ("Abort during cycle", "Reset while in motion. Machine position is likely lost due to sudden halt. Re-homing is highly recommended."),
    4: ("Probe fail", "Probe fail. Probe is not in the expected initial state before starting probe cycle when G38.2 and G38.3 is not triggered and G38.4 and G38.5 is triggered."),
    5: ("Probe fail", "Probe fail. Probe did not contact the workpiece within the programmed travel for G38.2 and G38.4."),
    6: ("Homing fail", "Homing fail. The active homing cycle was reset."),
    7: ("Homing fail", "Homing fail. Safety door was opened during homing cycle."),
    8: ("Homing fail", "Homing fail. Pull off travel failed to clear limit switch. Try increasing pull-off setting or check wiring."),
    9: ("Homing fail", "Homing fail. Could not find limit switch within search distances. Try increasing max travel, decreasing pull-off distance, or check wiring."),
    10: ("Homing fail", "Homing fail. Could not find the second limit switch of the dual (ganged) axis within the search distance (ENABLE_DUAL_AXIS builds)."),
}

#: grblHAL ``error:N`` (grblHAL/core errors.h; 59 and 67-69 are unused there): Grbl 1.1's
#: codes, two reworded, and grblHAL's own.
GRBLHAL_ERRORS: dict[int, tuple[str, str]] = {
    **GRBL_1_1_ERRORS,
    5: ("Setting disabled", "Homing cycle failure. Homing is not configured via settings."),
    18: ("Reset asserted", "Reset asserted."),
    19: ("Non positive value", "Non positive value."),
    38: ("Invalid gcode ID:38", "Tool number greater than max supported value or undefined tool selected."),
    39: ("Value out of range", "Value out of range."),
    40: ("Tool change pending", "G-code command not allowed when tool change is pending."),
    41: ("Spindle not running", "Spindle not running when motion commanded in CSS or spindle sync mode."),
    42: ("Illegal plane", "Plane must be ZX for threading."),
    43: ("Max feed rate exceeded", "Max. feed rate exceeded."),
    44: ("RPM out of range", "RPM out of range."),
    45: ("Limits engaged", "Only homing is allowed when a limit switch is engaged."),
    46: ("Homing required", "Home machine to continue."),
    47: ("Tool error", "ATC: current tool is not set. Set current tool with M61."),
    48: ("Value word conflict", "Value word conflict."),
    49: ("Self test failed", "Power on self test failed. A hard reset is required."),
    50: ("E-stop", "Emergency stop active."),
    51: ("Motor fault", "Motor fault."),
    52: ("Setting value out of range", "Setting value is out of range."),
    53: ("Setting disabled", "Setting is not available, possibly due to limited driver support."),
    54: ("Invalid retract position", "Retract position is less than drill depth."),
    55: ("Illegal homing configuration", "Attempt to home two auto squared axes at the same time."),
    56: ("Coordinate system locked", "Coordinate system is locked."),
    57: ("Unexpected demarcation", "Unexpected file demarcation."),
    58: ("Port unavailable", "Port is not available."),
    60: ("SD mount error", "SD card mount failed."),
    61: ("File read error", "File read failed."),
    62: ("Directory open failed", "Failed to open directory."),
    63: ("Directory not found", "Directory not found."),
    64: ("SD not mounted", "SD card not mounted."),
    65: ("File system not mounted", "File system not mounted."),
    66: ("File system read only", "File system is read only."),
    70: ("Bluetooth init error", "Bluetooth initialisation failed."),
    71: ("Expression unknown operation", "Unknown operation found in expression."),
    72: ("Expression divide by zero", "Divide by zero in expression attempted."),
    73: ("Expression argument out of range", "Too large or too small argument provided."),
    74: ("Expression invalid argument", "Argument is not valid for the operation."),
    75: ("Expression syntax error", "Expression is not valid."),
    76: ("Expression invalid result", "Either NAN (not a number) or infinity was returned from expression."),
    77: ("Authentication required", "Authentication required."),
    78: ("Access denied", "Access denied."),
    79: ("Not allowed", "Not allowed while critical event is active."),
    80: ("Flow control", "Flow statement only allowed in filesystem macro."),
    81: ("Flow control syntax", "Unknown flow statement."),
    82: ("Flow control stack overflow", "Stack overflow while executing flow statement."),
    83: ("Flow control out of memory", "Out of memory while executing flow statement."),
    84: ("File open failed", "Could not open file."),
    85: ("File system format failed", "File system format failed."),
    86: ("Auxiliary port unusable", "Auxiliary port is not usable."),
    253: ("User exception", "User defined error occurred."),
}

#: grblHAL ``ALARM:N`` (grblHAL/core alarms.h): 1-9 as Grbl 1.1, then its own (15 is Grbl's 10).
GRBLHAL_ALARMS: dict[int, tuple[str, str]] = {
    **{code: GRBL_1_1_ALARMS[code] for code in range(1, 10)},
    10: ("E-stop", "EStop asserted. Clear and reset."),
    11: ("Homing required", "Homing required. Execute homing command ($H) to continue."),
    12: ("Limits engaged", "Limit switch engaged. Clear before continuing."),
    13: ("Probe protection", "Probe protection triggered. Clear before continuing."),
    14: ("Spindle", "Spindle at speed timeout. Clear before continuing."),
    15: ("Homing fail", "Homing fail. Could not find second limit switch for auto squared axis within search distances. Try increasing max travel, decreasing pull-off distance, or check wiring."),
    16: ("Self test failed", "Power on selftest (POS) failed."),
    17: ("Motor fault", "Motor fault."),
    18: ("Homing fail", "Homing fail. Bad configuration."),
    19: ("Modbus exception", "Modbus exception (Alarm_ModbusException; alarms.c gives no text)."),
    20: ("Expander exception", "I/O expander exception (Alarm_ExpanderException; alarms.c gives no text)."),
    21: ("NVS failed", "Non-volatile storage failed (Alarm_NVS_Failed; alarms.c gives no text)."),
}


@dataclass(frozen=True)
class FirmwareCodes:
    """The code tables of one firmware.

    Examples
    --------
    >>> GRBL_1_1.alarm_message(10).split(":")[1]
    '10 (Homing fail)'
    >>> GRBLHAL.alarm_message(10).split(":")[1]
    '10 (E-stop)'
    >>> GRBL_1_1.keeps_position(2), GRBL_1_1.keeps_position(3)
    (True, False)
    """

    name: str
    errors: Mapping[int, tuple[str, str]]
    alarms: Mapping[int, tuple[str, str]]
    alarms_keeping_position: frozenset[int]

    def error_message(self, code: int) -> str:
        """``"error:22 (Undefined feed rate): Feed rate has not yet been set or is undefined."``"""
        name, text = self.errors.get(code, ("unknown error", f"Not in the {self.name} table."))
        return f"error:{code} ({name}): {text}"

    def alarm_message(self, code: int) -> str:
        """``"ALARM:1 (Hard limit): Hard limit has been triggered. ..."``"""
        name, text = self.alarms.get(code, ("unknown alarm", f"Not in the {self.name} table."))
        return f"ALARM:{code} ({name}): {text}"

    def keeps_position(self, code: int) -> bool:
        """The machine position is still known after this alarm (it may be unlocked)."""
        return code in self.alarms_keeping_position


GRBL_1_1 = FirmwareCodes("Grbl 1.1", GRBL_1_1_ERRORS, GRBL_1_1_ALARMS, frozenset({2}))
GRBLHAL = FirmwareCodes("grblHAL", GRBLHAL_ERRORS, GRBLHAL_ALARMS, frozenset({2, 14}))


def firmware_codes(banner: str | None) -> FirmwareCodes:
    """The tables of the firmware behind a start-up banner (``GrblHAL 1.1f [...]`` or
    ``Grbl 1.1h [...]``); Grbl 1.1 when unknown.

    Examples
    --------
    >>> firmware_codes("GrblHAL 1.1f ['$' or '$HELP' for help]").name
    'grblHAL'
    >>> firmware_codes("Grbl 1.1h ['$' for help]").name
    'Grbl 1.1'
    """
    return GRBLHAL if banner and banner.lower().startswith("grblhal") else GRBL_1_1


@dataclass(frozen=True)
class Setting:
    """One ``$N`` setting (``$N+i`` for axis ``i`` when ``per_axis``), its unit and Grbl's
    default; ``decimals`` as Grbl prints it."""

    number: int
    key: str
    unit: str
    default: float
    per_axis: bool = False
    decimals: int = 0


#: Grbl 1.1's settings (``$$``), in the order it lists them.
GRBL_SETTINGS: tuple[Setting, ...] = (
    Setting(0, "step_pulse", "microseconds", 10),
    Setting(1, "step_idle_delay", "milliseconds", 25),
    Setting(2, "step_port_invert", "mask", 0),
    Setting(3, "direction_port_invert", "mask", 0),
    Setting(4, "step_enable_invert", "boolean", 0),
    Setting(5, "limit_pins_invert", "boolean", 0),
    Setting(6, "probe_pin_invert", "boolean", 0),
    Setting(10, "status_report", "mask", 1),  # bit 0: MPos (else WPos), bit 1: Bf:
    Setting(11, "junction_deviation", "mm", 0.010, decimals=3),
    Setting(12, "arc_tolerance", "mm", 0.002, decimals=3),
    Setting(13, "report_inches", "boolean", 0),
    Setting(20, "soft_limits", "boolean", 0),
    Setting(21, "hard_limits", "boolean", 0),
    Setting(22, "homing_cycle", "boolean", 0),
    Setting(23, "homing_dir_invert", "mask", 0),
    Setting(24, "homing_feed", "mm/min", 25.0, decimals=3),
    Setting(25, "homing_seek", "mm/min", 500.0, decimals=3),
    Setting(26, "homing_debounce", "milliseconds", 250),
    Setting(27, "homing_pull_off", "mm", 1.0, decimals=3),
    Setting(30, "max_spindle_speed", "RPM", 1000),
    Setting(31, "min_spindle_speed", "RPM", 0),
    Setting(32, "laser_mode", "boolean", 0),
    Setting(100, "steps_per_unit", "steps/mm", 250.0, per_axis=True, decimals=3),
    Setting(110, "max_rate", "mm/min", 500.0, per_axis=True, decimals=3),
    Setting(120, "acceleration", "mm/s^2", 10.0, per_axis=True, decimals=3),
    Setting(130, "max_travel", "mm", 200.0, per_axis=True, decimals=3),
)
SETTINGS: Mapping[str, Setting] = {s.key: s for s in GRBL_SETTINGS}


def setting_number(key: str, axis: int = 0) -> int:
    """The ``$N`` of a setting (of axis ``axis``, 0 = X, for a per-axis one).

    Examples
    --------
    >>> setting_number("status_report"), setting_number("acceleration", 2)
    (10, 122)
    """
    return SETTINGS[key].number + (axis if SETTINGS[key].per_axis else 0)


def axis_settings(settings: Mapping[int, float], key: str, n_axes: int) -> list[float | None]:
    """One per-axis setting of every axis from a read-back ``{N: value}`` (None: not read).

    Examples
    --------
    >>> axis_settings({110: 5000.0, 111: 4000.0}, "max_rate", 3)
    [5000.0, 4000.0, None]
    """
    return [settings.get(setting_number(key, i)) for i in range(n_axes)]


def default_settings(n_axes: int) -> dict[int, float]:
    """Grbl's defaults as ``{N: value}`` for a controller with ``n_axes`` axes."""
    out: dict[int, float] = {}
    for s in GRBL_SETTINGS:
        for i in range(n_axes if s.per_axis else 1):
            out[s.number + i] = s.default
    return out


def settings_report(settings: Mapping[int, float]) -> list[str]:
    """The ``$N=value`` lines of ``$$`` as Grbl prints them (numbers in order).

    Examples
    --------
    >>> settings_report({11: 0.01, 0: 10, 100: 800})
    ['$0=10', '$11=0.010', '$100=800.000']
    """
    by_number = {s.number + i: s for s in GRBL_SETTINGS for i in range(9 if s.per_axis else 1)}
    lines = []
    for n in sorted(settings):
        decimals = by_number[n].decimals if n in by_number else 3
        lines.append(f"${n}={float(settings[n]):.{decimals}f}")
    return lines
