"""The reference host of the ROSArduinoBridge firmware, ported to Python 3.

Source: github.com/hbrobotics/ros_arduino_bridge, file
ros_arduino_python/src/ros_arduino_python/arduino_driver.py at commit
a960c8a88a6255d0104c92838045c06257c509d0 (branch indigo-devel, the repository's default;
the file's last change is 844f33b of 2017). Written anew from that source, behaviour for
behaviour, so that keepsight's emulator is tested against how that host talks:

- `connect()` opens the port (pyserial, 8N1, read and write timeouts 0.5 s), sleeps 1 s
  "to give the firmware time to wake up", sends `b` and requires the answer to be the baud
  rate; on a wrong or missing answer it sleeps 1 s more and asks once again, then gives up.
- Every command takes the lock, flushes the input, writes the command and `\\r`, and reads
  the answer one byte at a time up to `\\r` (the `\\n` of the firmware's CR LF stays in the
  buffer for the next flush). It gives up after `timeout / (timeout / 30)` = 30 reads.
- An answer that is empty, `Invalid Command` or missing makes it send the command once
  more (execute, execute_array). In execute_ack the retry counter is incremented outside
  its loop, so a board that keeps answering `Invalid Command` is asked forever: kept.
- `drive(right, left)` sends `m right left` with the arguments in that order (the
  firmware reads the first as the left wheel; the upstream base controller calls
  drive(v_left, v_right)). `PID_INTERVAL` is Python 2's `1000 / 30` = 33.

Changes, all forced by Python 3 or the test: bytes at the port (ASCII), print() not
needed, `threading.Lock` for `thread.allocate_lock`, `list(map(...))` for Python 2's
list-returning map, and `connect()` raises SerialException where the original printed a
traceback and called `os._exit(1)`. The unused `drive_m_per_s` (it needs attributes the
class never sets) and the analog/digital sensor caches are left out.
"""

import threading
import time
from math import degrees, radians

from serial import Serial
from serial.serialutil import SerialException

SERVO_MAX = 180
SERVO_MIN = 0


class ArduinoHost:
    N_ANALOG_PORTS = 6
    N_DIGITAL_PORTS = 12

    def __init__(self, port="/dev/ttyUSB0", baudrate=57600, timeout=0.5, motors_reversed=False):
        self.PID_RATE = 30  # a fixed property of the firmware's PID loop
        self.PID_INTERVAL = 1000 // 30
        self.port = port
        self.baudrate = baudrate
        self.timeout = timeout
        self.writeTimeout = timeout
        self.interCharTimeout = timeout / 30.0
        self.motors_reversed = motors_reversed
        self.mutex = threading.Lock()

    def connect(self):
        self.port = Serial(port=self.port, baudrate=self.baudrate, timeout=self.timeout,
                           write_timeout=self.writeTimeout)
        time.sleep(1)
        test = self.get_baud()
        if test != self.baudrate:
            time.sleep(1)
            test = self.get_baud()
            if test != self.baudrate:
                raise SerialException(f"Cannot connect to Arduino! (`b` answered {test!r})")

    def close(self):
        self.port.close()

    def send(self, cmd):
        self.port.write((cmd + "\r").encode("ascii"))

    def recv(self, timeout=0.5):
        timeout = min(timeout, self.timeout)
        c = b""
        value = b""
        attempts = 0
        while c != b"\r":
            c = self.port.read(1)
            value += c
            attempts += 1
            if attempts * self.interCharTimeout > timeout:
                return None
        return value.decode("ascii", "replace").strip("\r")

    def recv_ack(self):
        return self.recv(self.timeout) == "OK"

    def recv_int(self):
        try:
            return int(self.recv(self.timeout))
        except (TypeError, ValueError):
            return None

    def recv_array(self):
        try:
            return list(map(int, self.recv(self.timeout * self.N_ANALOG_PORTS).split()))
        except (AttributeError, ValueError):
            return []

    def _flush(self):
        try:
            self.port.flushInput()
        except Exception:
            pass

    def execute(self, cmd):
        """One integer; raises (int(None)) when there is none, as upstream."""
        with self.mutex:
            self._flush()
            value = None
            try:
                self.port.write((cmd + "\r").encode("ascii"))
                value = self.recv(self.timeout)
                attempts = 0
                while attempts < 1 and value in ("", "Invalid Command", None):
                    self._flush()
                    self.port.write((cmd + "\r").encode("ascii"))
                    value = self.recv(self.timeout)
                    attempts += 1
            except SerialException:
                value = None
        return int(value)

    def execute_array(self, cmd):
        with self.mutex:
            self._flush()
            self.port.write((cmd + "\r").encode("ascii"))
            values = self.recv_array()
            attempts = 0
            while attempts < 1 and values in ("", "Invalid Command", [], None):
                self._flush()
                self.port.write((cmd + "\r").encode("ascii"))
                values = self.recv_array()
                attempts += 1
            try:
                return list(map(int, values))
            except ValueError:
                return []

    def execute_ack(self, cmd):
        with self.mutex:
            self._flush()
            self.port.write((cmd + "\r").encode("ascii"))
            ack = self.recv(self.timeout)
            attempts = 0
            while attempts < 1 and ack in ("", "Invalid Command", None):
                self._flush()
                self.port.write((cmd + "\r").encode("ascii"))
                ack = self.recv(self.timeout)
            attempts += 1  # outside the loop, as upstream
            return ack == "OK"

    def update_pid(self, Kp, Kd, Ki, Ko):
        cmd = "u " + str(Kp) + ":" + str(Kd) + ":" + str(Ki) + ":" + str(Ko)
        self.execute_ack(cmd)

    def get_baud(self):
        try:
            return int(self.execute("b"))
        except (TypeError, ValueError):
            return None

    def get_encoder_counts(self):
        values = self.execute_array("e")
        if len(values) != 2:
            raise SerialException("Encoder count was not 2")
        if self.motors_reversed:
            values[0], values[1] = -values[0], -values[1]
        return values

    def reset_encoders(self):
        return self.execute_ack("r")

    def drive(self, right, left):
        """Speeds in encoder ticks per PID interval."""
        if self.motors_reversed:
            left, right = -left, -right
        return self.execute_ack("m %d %d" % (right, left))

    def stop(self):
        self.drive(0, 0)

    def analog_read(self, pin):
        return self.execute("a %d" % pin)

    def analog_write(self, pin, value):
        return self.execute_ack("x %d %d" % (pin, value))

    def digital_read(self, pin):
        return self.execute("d %d" % pin)

    def digital_write(self, pin, value):
        return self.execute_ack("w %d %d" % (pin, value))

    def pin_mode(self, pin, mode):
        return self.execute_ack("c %d %d" % (pin, mode))

    def servo_write(self, id, pos):
        """Position in radians, sent in degrees."""
        return self.execute_ack("s %d %d" % (id, min(SERVO_MAX, max(SERVO_MIN, degrees(pos)))))

    def servo_read(self, id):
        return radians(self.execute("t %d" % id))

    def ping(self, pin):
        return self.execute("p %d" % pin)
