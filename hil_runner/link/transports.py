"""The byte streams a link runs over: a pty master or any file descriptor (PIL's host
firmware), a serial port (HIL's board); the emulated board's socket is link/qemu.py's.
Each reads with a timeout and raises LinkError when the other end is gone."""

from __future__ import annotations

import os
import select
import time

from ..package import RunnerError


class LinkError(RunnerError):
    """The link failed in a way retries cannot fix (no answer, refused, wrong peer)."""


class FdTransport:
    """A pty master (or any fd): non-blocking reads with a timeout."""

    def __init__(self, fd: int):
        self.fd = fd

    def write(self, data: bytes) -> None:
        view = memoryview(data)
        try:
            while view:
                n = os.write(self.fd, view)
                view = view[n:]
        except OSError as exc:  # EIO: the firmware is gone
            raise LinkError(f"the firmware closed the link ({exc.strerror})") from exc

    def read(self, timeout: float) -> bytes:
        ready, _, _ = select.select([self.fd], [], [], max(0.0, timeout))
        if not ready:
            return b""
        try:
            return os.read(self.fd, 65536)
        except OSError as exc:  # EIO: the firmware closed its end
            raise LinkError(f"the firmware closed the link ({exc.strerror})") from exc

    def close(self) -> None:
        try:
            os.close(self.fd)
        except OSError:
            pass


class SerialTransport:
    """A serial port through pyserial (a board, or a pty slave in the tests)."""

    def __init__(self, port: str, baud: int):
        import serial

        try:
            self.port = serial.Serial(port, baud, timeout=0)
        except serial.SerialException as exc:
            errno_ = getattr(exc, "errno", None)
            text = str(exc)
            if errno_ == 2 or "No such file" in text:
                raise LinkError(f"no serial port {port}: is the board plugged in? (look for "
                                "/dev/ttyACM* or /dev/ttyUSB*)") from exc
            if errno_ == 13 or "Permission denied" in text:
                raise LinkError(f"permission denied on {port}: add yourself to the dialout "
                                "group (sudo usermod -aG dialout $USER) and log in again") \
                    from exc
            raise LinkError(f"cannot open {port}: {text}") from exc

    def write(self, data: bytes) -> None:
        self.port.write(data)

    def read(self, timeout: float) -> bytes:
        deadline = time.monotonic() + timeout
        while True:
            data = self.port.read(self.port.in_waiting or 1)
            if data or time.monotonic() >= deadline:
                return data
            time.sleep(0.0002)

    def close(self) -> None:
        self.port.close()
