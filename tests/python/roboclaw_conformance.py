"""BasicMicro's own RoboClaw host library (PyPI `basicmicro` 2.0.10) against a RoboClaw in
packet-serial mode on PORT (keepsight's motor emulator in the test suite).

    python roboclaw_conformance.py PORT BAUD QPPS

Every call goes through the library's public API except the two faults it cannot send: a
write with a corrupted CRC and a write split by a pause longer than the 10 ms packet
timeout. Those are built with the library's own CRC routine and written to its port.
Prints one JSON object: the observations and `failures` (empty when the controller behaved
as the library and the manual expect).
"""

import json
import sys
import time

from basicmicro import Basicmicro
from conformance_checks import Checks

ADDRESS = 0x80


def signed32(raw):
    """The library returns 32-bit fields (18/19 speeds, 79) as unsigned words."""
    return raw - (1 << 32) if raw & 0x80000000 else raw


def packet_with_crc(dev, data):
    """`data` and the CRC16 the library computes for it (its own table-driven routine)."""
    dev.crc_clear()
    for b in data:
        dev.crc_update(b)
    crc = dev._crc & 0xFFFF
    return bytes(data) + bytes([crc >> 8, crc & 0xFF])


def speed_m1(dev):
    ok, raw, status = dev.ReadSpeedM1(ADDRESS)
    return ok, signed32(raw), status


def reads(dev, c):
    ok, version = c.see("version", dev.ReadVersion(ADDRESS))
    c.expect(ok and version.endswith("\n") and "RoboClaw" in version, f"version {version!r}")
    c.expect(c.see("battery", dev.ReadMainBatteryVoltage(ADDRESS)) == (True, 120), "battery")
    c.expect(c.see("temperature", dev.ReadTemp(ADDRESS)) == (True, 250), "temperature")
    c.expect(c.see("error", dev.ReadError(ADDRESS)) == (True, 0), "status")
    c.expect(c.see("buffers", dev.ReadBuffers(ADDRESS)) == (True, 0x80, 0x80), "buffers")
    c.expect(c.see("reset", dev.ResetEncoders(ADDRESS)) is True, "reset encoders")
    c.expect(c.see("encoders_after_reset", dev.GetEncoders(ADDRESS)) == (True, 0, 0), "encoders at 0")


def speeds(dev, c):
    c.expect(dev.SpeedM1M2(ADDRESS, 1000, -1000) is True, "speed M1M2 acknowledged")
    time.sleep(0.5)
    ok1, s1, st1 = c.see("speed_m1", speed_m1(dev))
    ok2, raw2, st2 = dev.ReadSpeedM2(ADDRESS)
    s2 = c.see("speed_m2", signed32(raw2))
    c.see("speed_m2_raw", raw2)
    c.expect(ok1 and abs(s1 - 1000) <= 20 and st1 == 0, f"M1 speed {s1} status {st1}")
    c.expect(ok2 and abs(s2 + 1000) <= 20 and st2 == 1, f"M2 speed {s2} (raw {raw2}) status {st2}")
    ok, i1, i2 = dev.GetISpeeds(ADDRESS)
    c.expect(ok and abs(i1 - 1000) <= 20 and abs(signed32(i2) + 1000) <= 20, f"ispeeds {i1} {i2}")
    ok, e1, e2 = c.see("encoders_moving", dev.GetEncoders(ADDRESS))
    c.expect(ok and 300 < e1 < 600 and 300 < (1 << 32) - e2 < 600, f"encoders {e1} {e2}")
    ok, count, status = c.see("encoder_m2", dev.ReadEncM2(ADDRESS))
    c.expect(ok and status & 0b10 != 0, f"M2 encoder status {status} (bit 1: backward)")
    c.expect(dev.SpeedM1(ADDRESS, 400) is True and dev.SpeedM2(ADDRESS, -400) is True, "speed M1, M2")
    time.sleep(0.3)
    c.expect(abs(c.see("speed_m1_400", speed_m1(dev))[1] - 400) <= 10, "M1 at 400")


def accelerations(dev, c):
    c.expect(dev.SpeedAccelM1M2(ADDRESS, 2000, 1400, 1400) is True, "speed accel M1M2")
    time.sleep(0.25)
    mid = c.see("accel_mid", speed_m1(dev)[1])
    # 400 + 2000 counts/s^2 x 0.25 s = 900, less the motor's 30 ms lag.
    c.expect(700 <= mid <= 1000, f"halfway through the ramp at {mid} counts/s")
    time.sleep(0.5)
    c.expect(abs(c.see("accel_end", speed_m1(dev)[1]) - 1400) <= 20, "ramp reached 1400")
    c.expect(dev.SpeedAccelM1(ADDRESS, 100000, 200) is True, "speed accel M1")
    c.expect(dev.SpeedAccelM2(ADDRESS, 100000, 200) is True, "speed accel M2")
    time.sleep(0.3)
    c.expect(abs(c.see("accel_single", speed_m1(dev)[1]) - 200) <= 10, "M1 at 200")


def duty(dev, c, qpps):
    c.expect(dev.DutyM1M2(ADDRESS, 16384, -16384) is True, "duty M1M2")
    time.sleep(0.3)
    s = c.see("duty_half", speed_m1(dev)[1])
    c.expect(abs(s - qpps * 16384 / 32767) <= 0.01 * qpps, f"half duty at {s} counts/s (qpps {qpps})")


def corrupt_writes(dev, c):
    """A write with a bad CRC is not executed (no ack); nor one split by a 20 ms pause."""
    before = speed_m1(dev)[1]
    stop = packet_with_crc(dev, [ADDRESS, 37] + [0] * 8)
    bad = stop[:-1] + bytes([stop[-1] ^ 0x01])
    dev._port.reset_input_buffer()
    dev._port.write(bad)
    c.expect(c.see("bad_crc_answer", list(dev._port.read(1))) == [], "no answer to a bad CRC")
    time.sleep(0.2)
    after = c.see("speed_after_bad_crc", speed_m1(dev)[1])
    c.expect(abs(after - before) <= 20 and abs(after) > 100, f"bad-CRC stop executed: {before} -> {after}")
    dev._port.write(stop[:5])
    time.sleep(0.02)
    dev._port.write(stop[5:])
    c.expect(c.see("split_answer", list(dev._port.read(1))) == [], "no answer to a split packet")
    dev._port.write(stop)
    c.expect(c.see("whole_answer", list(dev._port.read(1))) == [0xFF], "ack of the whole packet")


def serial_timeout(dev, c):
    c.expect(dev.SetTimeout(ADDRESS, 0.3) is True, "set serial timeout")
    ok, t = c.see("timeout", dev.GetTimeout(ADDRESS))
    c.expect(ok and abs(t - 0.3) < 1e-9, f"serial timeout read back {t}")
    c.expect(dev.SpeedM1M2(ADDRESS, 800, 800) is True, "speed before the silence")
    time.sleep(0.7)  # nothing sent: the controller stops both motors after 0.3 s
    ok, e1, e2 = dev.GetEncoders(ADDRESS)
    time.sleep(0.2)
    ok2, f1, f2 = dev.GetEncoders(ADDRESS)
    c.see("timeout_encoders", [e1, e2, f1, f2])
    c.expect(ok and ok2 and (e1, e2) == (f1, f2), f"wheels still turning: {e1} {e2} -> {f1} {f2}")
    c.expect(c.see("speed_after_timeout", speed_m1(dev)[1]) == 0, "speed 0 after the serial timeout")
    dev.SetTimeout(ADDRESS, 0)


def main():
    port, baud, qpps = sys.argv[1], int(sys.argv[2]), float(sys.argv[3])
    c = Checks()
    dev = Basicmicro(port, baud)
    c.expect(dev.Open(), "open")
    for step in (reads, speeds, accelerations, lambda d, c: duty(d, c, qpps), corrupt_writes, serial_timeout):
        try:
            step(dev, c)
        except Exception as e:  # the library raises PacketTimeoutError on a silent controller
            c.failures.append(f"{getattr(step, '__name__', 'step')}: {type(e).__name__}: {e}")
    dev.close()
    print(json.dumps({"failures": c.failures, "observed": c.observed}))


if __name__ == "__main__":
    main()
