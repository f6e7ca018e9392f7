"""The ROSArduinoBridge reference host (ros_arduino_host.py, ported from the project's
arduino_driver.py) against a board on PORT (keepsight's motor emulator in the test suite).

    python arduino_conformance.py PORT BAUD

Connects the way the host does (1 s after opening, `b` must answer the baud rate), then
uses `u`, `r`, `e`, `m` and the other letters through the host's own methods, and checks
the firmware's behaviour: ticks per 33 ms frame, the 2 s auto-stop, `Invalid Command` for
a bare CR, the lenient parser. Prints one JSON object: the observations and `failures`
(empty when the board behaved as the firmware does).
"""

import json
import sys
import time
from math import radians

from ros_arduino_host import ArduinoHost
from conformance_checks import Checks


def rate(host, seconds):
    """Encoder counts per second of each wheel over `seconds`."""
    t1, e1 = time.monotonic(), host.get_encoder_counts()
    time.sleep(seconds)
    t2, e2 = time.monotonic(), host.get_encoder_counts()
    return [(b - a) / (t2 - t1) for a, b in zip(e1, e2)]


def base(host, c):
    host.update_pid(20, 12, 0, 50)
    c.expect(c.see("u", host.execute_ack("u 20:12:0:50")), "u answered OK")
    c.expect(c.see("r", host.reset_encoders()), "r answered OK")
    c.expect(c.see("e_after_r", host.get_encoder_counts()) == [0, 0], "encoders 0 after r")
    # drive(right, left) sends `m right left`: the firmware's left wheel gets 100.
    c.expect(c.see("m", host.drive(100, 50)), "m answered OK")
    time.sleep(0.3)
    left, right = c.see("rate", rate(host, 1.0))
    # 100 ticks per 33 ms frame = 3030 counts/s; a 30 Hz frame would give 3000 (1 % less).
    c.expect(abs(left - 100 * 1000 / 33) < 0.006 * 3030, f"left wheel at {left} counts/s")
    c.expect(abs(right - 50 * 1000 / 33) < 0.006 * 1515, f"right wheel at {right} counts/s")
    time.sleep(1.0)  # more than 2 s after the last `m`: the firmware stops the motors
    still = c.see("rate_after_auto_stop", rate(host, 0.3))
    c.expect(still == [0.0, 0.0], f"wheels after the auto-stop: {still} counts/s")
    host.stop()


def parser(host, c):
    with host.mutex:
        host._flush()
        host.send("")
        c.expect(c.see("bare_cr", host.recv()) == "Invalid Command", "a bare CR")
    # A missing argument is 0: `m 40` drives the left wheel alone.
    c.expect(host.execute_ack("m 40"), "m with one argument")
    time.sleep(0.2)
    left, right = c.see("rate_one_argument", rate(host, 0.3))
    c.expect(left > 1000 and right == 0.0, f"m 40 gave {left} {right} counts/s")
    host.stop()
    # No `o` upstream. (Not through execute_ack: it asks forever on Invalid Command.)
    with host.mutex:
        host._flush()
        host.send("o 10 10")
        c.expect(c.see("o", host.recv()) == "Invalid Command", "no `o` upstream")


def other_letters(host, c):
    c.expect(c.see("baud", host.get_baud()) == host.baudrate, "b")
    c.expect(c.see("analog_read", host.analog_read(0)) == 0, "a")
    c.expect(host.analog_write(3, 100), "x")
    c.expect(host.pin_mode(13, 1), "c")
    c.expect(host.digital_write(13, 1), "w")
    c.expect(c.see("digital_read", host.digital_read(13)) == 1, "d after w 13 1")
    c.expect(host.servo_write(0, radians(45)), "s")
    time.sleep(0.2)
    c.expect(abs(c.see("servo_read", host.servo_read(0)) - radians(45)) < 1e-9, "t after s")


def main():
    port, baud = sys.argv[1], int(sys.argv[2])
    c = Checks()
    host = ArduinoHost(port=port, baudrate=baud, timeout=0.5)
    t0 = time.monotonic()
    try:
        host.connect()
        c.see("connect_s", time.monotonic() - t0)
    except Exception as e:
        c.failures.append(f"connect: {e}")
    if not c.failures:
        for step in (base, parser, other_letters):
            try:
                step(host, c)
            except Exception as e:
                c.failures.append(f"{step.__name__}: {type(e).__name__}: {e}")
        host.close()
    print(json.dumps({"failures": c.failures, "observed": c.observed}))


if __name__ == "__main__":
    main()
