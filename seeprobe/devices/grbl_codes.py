# ruff: noqa: E501  (the tables keep one code per line, verbatim from the firmware)
"""GRBL 1.1 and grblHAL status (``error:N``) and alarm (``ALARM:N``) codes with their meanings.

Texts from Grbl 1.1's ``doc/csv/error_codes_en_US.csv`` and ``alarm_codes_en_US.csv``
(gnea/grbl) and, for the codes grblHAL adds, ``errors.c`` and ``alarms.c`` of grblHAL/core.
"""

from __future__ import annotations

#: ``error:N`` -> (short name, description). Codes 1-38 are Grbl 1.1; above 38 grblHAL.
ERROR_CODES: dict[int, tuple[str, str]] = {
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
    18: ("Reset asserted", "Reset asserted."),  # grblHAL
    19: ("Non positive value", "Non positive value."),  # grblHAL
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
    # grblHAL additions (grblHAL/core errors.c)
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
    253: ("User exception", "User defined error occurred."),
}

#: ``ALARM:N`` -> (short name, description). Codes 1-9 are Grbl 1.1; 10-18 grblHAL.
ALARM_CODES: dict[int, tuple[str, str]] = {
    1: ("Hard limit", "Hard limit has been triggered. Machine position is likely lost due to sudden halt. Re-homing is highly recommended."),
    2: ("Soft limit", "Soft limit alarm. G-code motion target exceeds machine travel. Machine position retained. Alarm may be safely unlocked."),
    3: ("Abort during cycle", "Reset while in motion. Machine position is likely lost due to sudden halt. Re-homing is highly recommended."),
    4: ("Probe fail", "Probe fail. Probe is not in the expected initial state before starting probe cycle when G38.2 and G38.3 is not triggered and G38.4 and G38.5 is triggered."),
    5: ("Probe fail", "Probe fail. Probe did not contact the workpiece within the programmed travel for G38.2 and G38.4."),
    6: ("Homing fail", "Homing fail. The active homing cycle was reset."),
    7: ("Homing fail", "Homing fail. Safety door was opened during homing cycle."),
    8: ("Homing fail", "Homing fail. Pull off travel failed to clear limit switch. Try increasing pull-off setting or check wiring."),
    9: ("Homing fail", "Homing fail. Could not find limit switch within search distances. Try increasing max travel, decreasing pull-off distance, or check wiring."),
    # grblHAL additions (grblHAL/core alarms.c)
    10: ("E-stop", "EStop asserted. Clear and reset."),
    11: ("Homing required", "Homing required. Execute homing command ($H) to continue."),
    12: ("Limits engaged", "Limit switch engaged. Clear before continuing."),
    13: ("Probe protection", "Probe protection triggered. Clear before continuing."),
    14: ("Spindle", "Spindle at speed timeout. Clear before continuing."),
    15: ("Homing fail", "Homing fail. Could not find second limit switch for auto squared axis within search distances. Try increasing max travel, decreasing pull-off distance, or check wiring."),
    16: ("Self test failed", "Power on selftest (POS) failed."),
    17: ("Motor fault", "Motor fault."),
    18: ("Homing fail", "Homing fail. Bad configuration."),
}


def error_message(code: int) -> str:
    """The meaning of ``error:code``, e.g. ``"error:22 (Undefined feed rate): Feed rate ..."``."""
    name, text = ERROR_CODES.get(code, ("unknown error", "Not in the Grbl 1.1 or grblHAL tables."))
    return f"error:{code} ({name}): {text}"


def alarm_message(code: int) -> str:
    """The meaning of ``ALARM:code``, e.g. ``"ALARM:1 (Hard limit): Hard limit has been ..."``."""
    name, text = ALARM_CODES.get(code, ("unknown alarm", "Not in the Grbl 1.1 or grblHAL tables."))
    return f"ALARM:{code} ({name}): {text}"
