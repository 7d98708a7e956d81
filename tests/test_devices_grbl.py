"""The GRBL driver against the pty emulator: the driver opens the pty slave through pyserial
exactly as it would open /dev/ttyUSB0."""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

import pytest
import serial

from seeprobe.devices.base import DeviceFault, MotionController
from seeprobe.devices.grbl import GrblController, format_move, parse_status
from seeprobe.devices.grbl_codes import GRBL_1_1, GRBLHAL, firmware_codes

sys.path.insert(0, str(Path(__file__).parent))
from grbl_emulator import Fault, GrblEmulator  # noqa: E402


@pytest.fixture
def emu():
    with GrblEmulator(axes="XYZ", time_scale=20.0) as e:
        yield e


def controller(port: str, **kw) -> GrblController:
    kw.setdefault("timeout_s", 2.0)
    return GrblController(port, **kw)


# ---------------------------------------------------------------- tables and parsing
def test_code_tables_follow_the_firmware():
    assert set(GRBL_1_1.errors) == set(range(1, 18)) | set(range(20, 39))  # Grbl 1.1h csv
    assert set(GRBL_1_1.alarms) == set(range(1, 11))
    assert set(range(1, 22)) == set(GRBLHAL.alarms)  # grblHAL alarms.h up to Alarm_NVS_Failed
    assert set(range(1, 59)) | set(range(60, 67)) | set(range(70, 87)) | {253} == set(GRBLHAL.errors)
    assert GRBL_1_1.error_message(22).startswith("error:22 (Undefined feed rate): Feed rate has not")
    # the same code means different things: Grbl 1.1h's dual-axis homing, grblHAL's E-stop
    assert "E-stop" not in GRBL_1_1.alarm_message(10) and "dual" in GRBL_1_1.alarm_message(10)
    assert GRBLHAL.alarm_message(10).startswith("ALARM:10 (E-stop)")
    assert GRBLHAL.alarm_message(15).split("(")[1].startswith("Homing fail")
    assert GRBL_1_1.error_message(85).endswith("(unknown error): Not in the Grbl 1.1 table.")
    assert GRBLHAL.error_message(85).startswith("error:85 (File system format failed)")
    assert "unknown" in GRBLHAL.error_message(199)
    assert firmware_codes("GrblHAL 1.1f ['$' or '$HELP' for help]") is GRBLHAL
    assert firmware_codes("Grbl 1.1h ['$' for help]") is GRBL_1_1


def test_alarms_that_keep_the_position():
    for codes in (GRBL_1_1, GRBLHAL):
        assert codes.keeps_position(2)  # soft limit: "Machine position retained"
        assert not any(codes.keeps_position(c) for c in (1, 3, 4, 5))  # hard limit, reset, probe
    assert GRBLHAL.keeps_position(14) and not GRBLHAL.keeps_position(10)


def test_parse_status_mpos_wco_and_buffer():
    s = parse_status("<Run|MPos:10.000,2.500,-1.000|Bf:14,120|FS:600,0|WCO:1.000,2.000,3.000>", "xyz")
    assert s.state == "Run" and s.substate is None
    assert s.machine == {"x": 10.0, "y": 2.5, "z": -1.0}
    assert s.work == {"x": 9.0, "y": 0.5, "z": -4.0}
    assert (s.planner_blocks_free, s.rx_bytes_free, s.feed_mm_min) == (14, 120, 600.0)


def test_parse_status_wpos_uses_last_wco_and_inches():
    s = parse_status("<Hold:0|WPos:1.0000,0.0000,0.0000|FS:0,0>", "xyz", wco={"x": 0.5, "y": 0, "z": 0},
                     inches=True)
    assert s.state == "Hold" and s.substate == 0
    assert s.work["x"] == pytest.approx(25.4)
    assert s.machine["x"] == pytest.approx(25.4 + 0.5)


def test_parse_status_rejects_wrong_axis_count_and_garbage():
    with pytest.raises(ValueError, match="3 axis values"):
        parse_status("<Idle|MPos:0,0,0|FS:0,0>", "xyzac")
    with pytest.raises(ValueError):
        parse_status("ok", "xyz")


def test_format_move():
    assert format_move({"x": 1, "a": -2.5}, 600) == "G1 X1.0000 A-2.5000 F600"
    assert format_move({"z": -1e-9}, 600) == "G1 Z0.0000 F600"


def test_from_config_reads_the_device_section_and_needs_a_port():
    c = GrblController.from_config({"driver": "grbl", "port": "/dev/ttyUSB9", "baud": 250000,
                                    "timeout_s": 3, "homing": True, "feed_mm_min": 1200,
                                    "streaming": "character-counting", "unmodelled_errors": True})
    assert (c.port, c.baud, c.timeout_s, c.homing, c.feed_mm_min, c.streaming) == (
        "/dev/ttyUSB9", 250000, 3.0, True, 1200.0, "character-counting")
    assert isinstance(c, MotionController)
    with pytest.raises(ValueError, match="device.port"):
        GrblController.from_config({"driver": "grbl", "port": None})


# ---------------------------------------------------------------- connecting
def test_connect_reads_banner_build_info_and_settings(emu):
    with controller(emu.port) as c:
        d = c.describe()
    assert d["firmware"] == "Grbl 1.1h ['$' for help]"
    assert d["build_info"]["VER"].startswith("1.1h")
    assert d["rx_buffer_bytes"] == 128 and d["axes"] == ["x", "y", "z"]
    assert d["settings"]["$100"] == 800.0 and d["position_report"] == "MPos"
    assert "G21 G90 G94" in emu.lines and "$I" in emu.lines and "$$" in emu.lines


def test_connect_soft_resets_a_board_that_does_not_reset_on_open():
    with GrblEmulator(reset_on_open=False) as e:
        t0 = time.monotonic()
        with controller(e.port, boot_wait_s=0.2) as c:
            assert c.banner.startswith("Grbl 1.1h")
        assert e.resets == 1 and time.monotonic() - t0 < 2.0


def test_no_banner_is_a_fault_naming_the_port():
    with GrblEmulator(reset_on_open=False, faults=[Fault("mute", on_line="$")]) as e:
        e.muted = True
        with pytest.raises(DeviceFault, match=rf"GRBL on {e.port}: no start-up banner"):
            controller(e.port, boot_wait_s=0.1, timeout_s=0.3).connect()


def test_grbl_0_9_is_refused_with_a_reason():
    with GrblEmulator(variant="grbl0.9") as e:
        with pytest.raises(DeviceFault, match="Grbl 0.9j.*flash Grbl 1.1 or grblHAL"):
            controller(e.port).connect()


def test_missing_port_is_a_device_fault():
    with pytest.raises(DeviceFault, match="/dev/nonexistent-tty: cannot open the port .No such file"):
        controller("/dev/nonexistent-tty").connect()


def test_a_port_in_use_by_another_run_is_refused(emu):
    with controller(emu.port):
        with pytest.raises(DeviceFault, match=r"cannot open the port \(in use by another program"):
            controller(emu.port).connect()


def test_locked_controller_is_unlocked_with_dollar_x():
    with GrblEmulator(homing_enabled=True) as e:
        with controller(e.port) as c:
            assert c.unlocked_alarm and not c.homed
            assert c.move_to({"x": 1.0})["x"] == pytest.approx(1.0)
        assert "$X" in e.lines


def test_homing_when_the_protocol_asks():
    with GrblEmulator(homing_enabled=True) as e:
        e.position = {"X": 5.0, "Y": 5.0, "Z": 5.0}
        seen: list = []
        c = controller(e.port, homing=True)
        c.on_status = seen.append  # every status report, from the connect on
        with c:
            assert c.homed and not c.unlocked_alarm
            assert c.position() == {"x": 0.0, "y": 0.0, "z": 0.0}
            assert any(s.state == "Home" for s in seen)
        assert "$H" in e.lines and "$X" not in e.lines


def test_homing_not_enabled_reports_error_5_meaning(emu):
    with pytest.raises(DeviceFault, match=r"error:5 \(Setting disabled\): Homing cycle failure.*'\$H'"):
        controller(emu.port, homing=True).connect()


# ---------------------------------------------------------------- moving
def test_move_waits_until_idle_and_reports_status_mid_move():
    seen: list = []
    with GrblEmulator(time_scale=10.0) as e, controller(e.port, poll_interval_s=0.01) as c:
        c.on_status = seen.append
        pos = c.move_to({"x": 10.0, "y": -5.0})
        assert pos == {"x": 10.0, "y": -5.0, "z": 0.0}
        assert e.machine_position() == {"X": 10.0, "Y": -5.0, "Z": 0.0}
        running = [s for s in seen if s.state == "Run"]
        assert len(running) >= 3
        assert any(0.5 < s.work["x"] < 9.5 for s in running)  # a position between start and end
        assert seen[-1].state == "Idle"
        assert "G1 X10.0000 Y-5.0000 F600" in e.lines and "G4 P0" in e.lines


def test_move_timing_follows_the_feed_rate():
    with GrblEmulator(time_scale=10.0) as e, controller(e.port) as c:
        t0 = time.monotonic()
        c.move_to({"x": 10.0})  # 10 mm at 600 mm/min = 1 s emulated = 0.1 s here
        assert 0.09 < time.monotonic() - t0 < 0.6


def test_work_coordinates_from_wpos_and_from_mpos_minus_wco():
    for wpos in (False, True):
        with GrblEmulator(report_wpos=wpos, wco={"X": 100.0, "Y": -20.0}, time_scale=200) as e, controller(e.port) as c:
            assert c.move_to({"x": 3.0, "y": 4.0}) == {"x": 3.0, "y": 4.0, "z": 0.0}
            assert e.machine_position()["X"] == pytest.approx(103.0)
            assert c.last_status.machine["x"] == pytest.approx(103.0)
            assert c.describe()["wco"] == {"x": 100.0, "y": -20.0, "z": 0.0}


def test_grblhal_five_axes_from_build_info():
    with GrblEmulator(axes="XYZABC", variant="grblhal") as e, controller(e.port) as c:
        assert c.axes == ("x", "y", "z", "a", "b", "c")
        assert c.banner.startswith("GrblHAL")
        pos = c.move_to({"x": 1.0, "y": 2.0, "z": -3.0, "a": 30.0, "c": -45.0})
        assert pos == {"x": 1.0, "y": 2.0, "z": -3.0, "a": 30.0, "b": 0.0, "c": -45.0}


def test_an_axis_the_controller_lacks_is_refused_before_sending(emu):
    with controller(emu.port) as c:
        with pytest.raises(DeviceFault, match="has axes XYZ, cannot move A"):
            c.move_to({"a": 1.0})
    assert not any(line.startswith("G1") for line in emu.lines)


@pytest.mark.parametrize("streaming", ["send-response", "character-counting"])
def test_queued_moves_stream_within_the_receive_buffer(streaming):
    path = [{"x": 0.1 * i, "y": 0.05 * i, "z": 0.01 * i} for i in range(1, 41)]
    with GrblEmulator(time_scale=200.0) as e, controller(e.port, streaming=streaming) as c:
        pos = c.move_path(path)
        assert pos == pytest.approx({"x": 4.0, "y": 2.0, "z": 0.4}, abs=1e-3)
        assert e.rx_overflows == 0 and e.rx_peak <= 127
        assert e.moves_received == 40
        if streaming == "character-counting":
            assert e.rx_peak > 60  # several lines were in the buffer at once
        else:
            assert e.rx_peak <= len("G1 X0.0000 Y0.0000 Z0.0000 F600") + 2


def test_the_emulator_drops_what_overflows_its_receive_buffer(emu):
    # a naive sender that ignores the buffer: Grbl would lose characters
    with serial.Serial(emu.port, 115200, timeout=0.5) as raw:
        time.sleep(0.1)
        raw.reset_input_buffer()
        raw.write(b"$X\n" + b"G1 X1.0000 Y1.0000 Z1.0000 F600\n" * 12)
        time.sleep(0.3)
    assert emu.rx_overflows > 0


# ---------------------------------------------------------------- faults
def test_error_reply_is_a_fault_with_its_meaning_port_and_line():
    with GrblEmulator(faults=[Fault("error", on_move=2, code=22)]) as e, controller(e.port) as c:
        c.move_to({"x": 1.0})
        with pytest.raises(DeviceFault) as info:
            c.move_to({"x": 2.0})
    msg = str(info.value)
    assert msg.startswith(f"GRBL on {e.port}: error:22 (Undefined feed rate)")
    assert "'G1 X2.0000 F600'" in msg and "\n" not in msg


def test_error_while_streaming_stops_the_queued_moves():
    path = [{"x": float(i)} for i in range(1, 11)]
    with GrblEmulator(time_scale=5.0, faults=[Fault("error", on_move=4, code=33)]) as e:
        with controller(e.port, streaming="character-counting") as c:
            with pytest.raises(DeviceFault, match=r"error:33 .*'G1 X4.0000 F600'"):
                c.move_path(path)
        time.sleep(0.05)
        assert not e.planner and e.state == "Idle"  # held, then reset: no ALARM:3
        assert e.machine_position()["X"] < 4.0


def test_hard_limit_alarm_mid_move():
    with GrblEmulator(faults=[Fault("alarm", on_move=1, at_fraction=0.5)]) as e, controller(e.port) as c:
        with pytest.raises(DeviceFault, match=r"ALARM:1 \(Hard limit\): .* \(last command 'G"):
            c.move_to({"x": 10.0})
        assert e.machine_position()["X"] == pytest.approx(5.0, abs=0.01)


def test_soft_limit_alarm():
    with GrblEmulator(soft_limits={"X": (-1.0, 50.0)}) as e, controller(e.port) as c:
        with pytest.raises(DeviceFault, match=r"ALARM:2 \(Soft limit\).*X80.0000"):
            c.move_to({"x": 80.0})


def test_silence_is_a_timeout_fault():
    with GrblEmulator(faults=[Fault("mute", on_move=1)]) as e, controller(e.port, timeout_s=0.3) as c:
        t0 = time.monotonic()
        with pytest.raises(DeviceFault, match=r"no answer within 0.3 s \(last command 'G1 X1.0000"):
            c.move_to({"x": 1.0})
        assert time.monotonic() - t0 < 3.0


def test_disconnect_mid_move():
    with GrblEmulator(time_scale=5.0, faults=[Fault("disconnect", on_move=2)]) as e:
        c = controller(e.port)
        c.connect()
        c.move_to({"x": 1.0})
        with pytest.raises(DeviceFault, match=r"serial line lost .*'G"):
            c.move_to({"x": 2.0})
        c.close()  # closing a lost line does not raise


def test_unexpected_reset_mid_move():
    with GrblEmulator(time_scale=5.0, faults=[Fault("reset", on_move=1)]) as e, controller(e.port) as c:
        with pytest.raises(DeviceFault, match="reset unexpectedly"):
            c.move_to({"y": 3.0})


def test_abort_holds_then_resets_keeping_the_position():
    with GrblEmulator(time_scale=2.0) as e, controller(e.port) as c:
        c._write(b"G1 X50 F600\n")
        time.sleep(0.3)
        c.abort()
        time.sleep(0.05)
        assert e.resets >= 2 and not e.planner
        assert e.state == "Idle"  # hold first: Grbl keeps position, no ALARM:3
        assert 0.5 < e.machine_position()["X"] < 50.0
        assert c.position()["x"] == pytest.approx(e.machine_position()["X"], abs=1e-3)


def test_reconnect_to_a_restarted_controller_on_a_new_port():
    with GrblEmulator(faults=[Fault("disconnect", on_move=1)]) as first, GrblEmulator() as second:
        assert second.port != first.port
        c = controller(first.port)
        c.connect()
        with pytest.raises(DeviceFault):
            c.move_to({"x": 5.0})
        c.close()
        with controller(second.port) as c2:
            assert c2.move_to({"x": 5.0})["x"] == 5.0


def test_emulator_as_a_helper_process():
    proc = subprocess.Popen([sys.executable, str(Path(__file__).with_name("grbl_emulator.py")),
                             "--axes", "XYZAC", "--time-scale", "50"],
                            stdout=subprocess.PIPE, text=True)
    try:
        port = proc.stdout.readline().strip()
        assert port.startswith("/dev/")
        with controller(port, axes="xyzac") as c:
            assert c.move_to({"a": 10.0, "c": 20.0})["c"] == 20.0
    finally:
        proc.terminate()
        proc.wait(timeout=5)


def ctrl_c_during(c: GrblController, x_mm: float, *, beyond_mm: float) -> None:
    """Move X to ``x_mm``; Ctrl-C as soon as a status report shows it past ``beyond_mm``."""
    def interrupt(status):
        if status.state == "Run" and status.work["x"] > beyond_mm:
            raise KeyboardInterrupt

    c.on_status = interrupt
    with pytest.raises(KeyboardInterrupt):
        c.move_to({"x": x_mm})
    time.sleep(0.05)


def test_ctrl_c_mid_move_holds_and_resets_the_controller():
    with GrblEmulator(time_scale=2.0) as e, controller(e.port, poll_interval_s=0.01) as c:
        ctrl_c_during(c, 40.0, beyond_mm=1.0)
        assert not e.planner and e.state == "Idle"  # feed hold, then Ctrl-X: no ALARM:3
        assert 1.0 < e.machine_position()["X"] < 40.0
        assert e.lines.count("G1 X40.0000 F600") == 1


def test_home_after_a_homing_connect_is_not_repeated():
    with GrblEmulator(homing_enabled=True) as e, controller(e.port, homing=True) as c:
        c.home()
        assert e.lines.count("$H") == 1
        c.move_to({"x": 2.0})
        c.home()
        assert e.lines.count("$H") == 2 and c.position()["x"] == 0.0


def test_a_move_held_longer_than_the_timeout_is_a_fault():
    from seeprobe.devices.grbl import FEED_HOLD

    with GrblEmulator(time_scale=2.0, acceleration_mm_s2=1000.0) as e, \
            controller(e.port, timeout_s=0.3) as c:
        def press_hold(status):
            if status.state == "Run" and e.hold is False and status.work["x"] > 0.5:
                c._write(FEED_HOLD)  # someone pressed the feed-hold button

        c.on_status = press_hold
        t0 = time.monotonic()
        with pytest.raises(DeviceFault, match=r"held in state Hold:0 for more than 0.3 s .*'G1 X30"):
            c.move_to({"x": 30.0})
        assert time.monotonic() - t0 < 5
        time.sleep(0.05)
        assert not e.planner and e.state == "Idle"


# ---------------------------------------------------------------- a lossy line
@pytest.mark.parametrize("lost,buffer_report", [(Fault("drop-ok", on_move=1), True),
                                                 (Fault("drop-ok", on_line="G4 P0"), True),
                                                 (Fault("drop-ok", on_move=1), False)])
def test_a_lost_ok_is_recovered_when_idle_at_the_target(lost, buffer_report):
    timeout_s = 0.6
    with GrblEmulator(time_scale=50.0, faults=[lost], report_buffer=buffer_report) as e, \
            controller(e.port, timeout_s=timeout_s) as c:
        assert ("Bf:" in c._query_status().raw) is buffer_report
        t0 = time.monotonic()
        pos = c.move_to({"x": 5.0})
        elapsed = time.monotonic() - t0
        assert e.oks_dropped == 1
        assert pos["x"] == pytest.approx(5.0) and e.machine_position()["X"] == pytest.approx(5.0)
        assert timeout_s < elapsed < 2 * timeout_s  # waited timeout_s Idle at the target, no more
        (kind, message), = c.take_events()
        assert kind == "device" and "lost acknowledgement" in message and "X5.000" in message
        assert c.move_to({"x": 6.0})["x"] == pytest.approx(6.0)  # the accounting is straight again
        assert c.take_events() == []


def test_a_lost_ok_while_character_counting_queued_moves():
    path = [{"x": 0.5 * i, "y": 0.25 * i} for i in range(1, 31)]
    with GrblEmulator(time_scale=200.0, faults=[Fault("drop-ok", on_move=7)]) as e, \
            controller(e.port, streaming="character-counting", timeout_s=0.4) as c:
        t0 = time.monotonic()
        pos = c.move_path(path)
        assert time.monotonic() - t0 < 2 * 0.4 + 1.0
        assert pos == pytest.approx({"x": 15.0, "y": 7.5, "z": 0.0}, abs=1e-3)
        assert e.oks_dropped == 1 and e.moves_received == 30 and e.rx_overflows == 0
        assert any("lost acknowledgement" in m for _, m in c.take_events())


def test_an_unanswered_line_away_from_the_target_is_a_fault_naming_it():
    with GrblEmulator(time_scale=50.0, faults=[Fault("swallow", on_move=2)]) as e, \
            controller(e.port, timeout_s=0.6) as c:
        c.move_to({"x": 1.0})
        t0 = time.monotonic()
        with pytest.raises(DeviceFault, match=r"'G1 X2.0000 F600' was never answered: Idle at X1.000"):
            c.move_to({"x": 2.0})
        assert 0.6 < time.monotonic() - t0 < 2 * 0.6


def test_garbled_status_reports_are_tolerated_then_quoted():
    with GrblEmulator(time_scale=20.0, faults=[Fault("garble", on_move=1, code=2)]) as e, \
            controller(e.port) as c:
        assert c.move_to({"x": 3.0})["x"] == pytest.approx(3.0)
        assert e.garbled_reports == 2 and c.bad_status_lines == 2
    with GrblEmulator(time_scale=20.0, faults=[Fault("garble", on_move=1, code=1000)]) as e, \
            controller(e.port) as c:
        with pytest.raises(DeviceFault, match=r"4 unparseable status reports in a row, the last '<\w+\|MPos:"):
            c.move_to({"x": 3.0})


# ---------------------------------------------------------------- a safe abort
def _status_line(raw: serial.Serial) -> str:
    raw.reset_input_buffer()
    raw.write(b"?")
    while not (line := raw.readline().decode().strip()).startswith("<"):
        assert line or raw.in_waiting, "no status report"
    return line


def test_the_emulated_hold_decelerates_and_a_reset_before_hold_0_is_alarm_3():
    with GrblEmulator(time_scale=1.0, acceleration_mm_s2=50.0) as e:
        with serial.Serial(e.port, 115200, timeout=0.2) as raw:
            time.sleep(0.1)
            raw.write(b"G1 X100 F3000\n")  # 50 mm/s: stops in 1 s over 25 mm
            time.sleep(0.2)
            raw.write(b"!")
            time.sleep(0.05)
            assert _status_line(raw).startswith("<Hold:1|")
            x_hold = e.machine_position()["X"]
            raw.write(b"\x18")  # while still decelerating
            time.sleep(0.05)
        assert e.state == "Alarm" and e.alarm_code == 3
        assert x_hold < e.machine_position()["X"] < x_hold + 25.0 + 0.1
    with GrblEmulator(time_scale=20.0, acceleration_mm_s2=50.0) as e:
        with serial.Serial(e.port, 115200, timeout=0.2) as raw:
            time.sleep(0.1)
            raw.write(b"G1 X100 F3000\n")
            time.sleep(0.02)
            raw.write(b"!")
            deadline = time.monotonic() + 1.0
            while not e.hold and time.monotonic() < deadline:  # the emulator reads '!' a little later
                time.sleep(0.001)
            x_hold = 100.0 * e._hold_from  # where the hold began (the block runs X0 -> X100)
            time.sleep(0.1)  # 2 s emulated: the hold is complete
            assert _status_line(raw).startswith("<Hold:0|")
            assert e.machine_position()["X"] == pytest.approx(x_hold + 25.0, abs=0.2)  # v^2 / 2a
            raw.write(b"\x18")
            time.sleep(0.05)
        assert e.state == "Idle" and e.alarm_code is None


def test_ctrl_c_during_a_fast_move_waits_for_the_hold_to_complete():
    # 1600 mm/min at 10 mm/s^2: 2.7 s and 36 mm to stop, longer than timeout_s (0.3 s here)
    with GrblEmulator(time_scale=4.0) as e, \
            controller(e.port, feed_mm_min=1600, timeout_s=0.3, poll_interval_s=0.01) as c:
        assert c.stop_time_s() == pytest.approx(1.5 * (1600 / 60) / 10 + 0.5)
        ctrl_c_during(c, 200.0, beyond_mm=5.0)
        assert e.state == "Idle" and e.alarm_code is None and not e.planner  # no ALARM:3
        stopped = e.machine_position()["X"]
        assert 5.0 + 30.0 < stopped < 5.0 + 45.0  # ~ v^2/2a = 35.6 mm beyond the interrupt
        (kind, message), = c.take_events()
        assert kind == "device" and "stopped (Hold:0) at X" in message
        assert float(message.split("at X")[1].split()[0]) == pytest.approx(stopped, abs=1e-3)
        assert c.position()["x"] == pytest.approx(stopped, abs=1e-3)


# ---------------------------------------------------------------- alarms at connect
@pytest.mark.parametrize("variant,code,name", [("grbl", 1, "Hard limit"), ("grbl", 10, "Homing fail"),
                                               ("grblhal", 10, "E-stop"), ("grbl", 3, "Abort during cycle")])
def test_an_alarm_that_may_lose_the_position_is_not_unlocked(variant, code, name):
    with GrblEmulator(variant=variant, startup_alarm=code) as e:
        with pytest.raises(DeviceFault, match=rf"is in ALARM:{code} \({name}\), after which the machine "
                                              r"position may be lost; home it \(device.homing: true"):
            controller(e.port).connect()
        assert "$X" not in e.lines and e.state == "Alarm"
        with controller(e.port, confirm_position=True, boot_wait_s=0.3) as c:  # operator checked
            assert c.unlocked_alarm and c.move_to({"x": 1.0})["x"] == 1.0
            (kind, message), = c.take_events()
        assert kind == "position-confirmed" and f"ALARM:{code}" in message


def test_a_position_losing_alarm_is_homed_away_and_a_soft_limit_unlocked():
    with GrblEmulator(startup_alarm=1, homing_enabled=True) as e, controller(e.port, homing=True) as c:
        assert c.homed and "$H" in e.lines and "$X" not in e.lines
        assert [k for k, _ in c.take_events()] == ["homed"]
    with GrblEmulator(startup_alarm=2) as e, controller(e.port) as c:
        assert c.unlocked_alarm and "$X" in e.lines
        (kind, message), = c.take_events()
        assert kind == "device" and "ALARM:2 (Soft limit)" in message


def test_a_hard_limit_mid_move_is_a_position_lost_event():
    with GrblEmulator(faults=[Fault("alarm", on_move=1)]) as e, controller(e.port) as c:
        with pytest.raises(DeviceFault, match=r"ALARM:1 \(Hard limit\)"):
            c.move_to({"x": 10.0})
        (kind, message), = c.take_events()
    assert kind == "position-lost" and "'G1 X10.0000 F600'" in message


def test_missing_axes_of_an_xyz_controller(emu):
    with controller(emu.port) as c:
        assert c.missing_axes("xyz") == [] and c.missing_axes("xyzac") == ["A", "C"]


@pytest.mark.parametrize("module", ["seeprobe.devices.grbl_codes", "seeprobe.devices.ports"])
def test_the_examples_in_the_docstrings_hold(module):
    import doctest
    import importlib

    result = doctest.testmod(importlib.import_module(module))
    assert result.attempted > 0 and result.failed == 0
