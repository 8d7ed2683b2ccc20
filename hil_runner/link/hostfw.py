"""The host firmware as a child process on a pseudo-terminal (PIL, and CI's HIL path)."""

from __future__ import annotations

import os
import subprocess
import tty
from dataclasses import dataclass
from pathlib import Path

from ..bind import build_library
from ..children import parent_watch
from ..package import Package, RunnerError

FIRMWARE_SOURCES = ["firmware/firmware.c", "firmware/protocol.c", "firmware/hal_posix.c",
                    "controller_float.c", "kernels_float.c"]


def build_firmware(pkg: Package, build_dir: Path | None = None,
                   boot_config: Path | None = None) -> Path:
    """The POSIX host firmware of ``pkg`` (float build, as on the C2000); with
    ``boot_config`` (a ``<robot>_config.c`` of hil-run export-config) it boots
    configured."""
    if boot_config is None:
        return build_library(pkg, FIRMWARE_SOURCES, "firmware", build_dir, executable=True)
    return build_library(pkg, FIRMWARE_SOURCES, "firmware_boot", build_dir, executable=True,
                         extra_cflags=["-DFW_BOOT_CONFIG"], extra_sources=[boot_config])




@dataclass
class HostFirmware:
    proc: subprocess.Popen
    fd: int  # our end of the pty
    port: str  # the path of the other end, for pyserial (hil) users

    def stop(self) -> str:
        """Close our end (the firmware exits on it) and return its stderr."""
        try:
            os.close(self.fd)
        except OSError:
            pass
        try:
            _, err = self.proc.communicate(timeout=5)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            _, err = self.proc.communicate()
        return err or ""


def start(pkg: Package, ts: float, watchdog_periods: int = 40, realtime: bool = False,
          give_port: bool = False, build_dir: Path | None = None,
          boot_config: Path | None = None) -> HostFirmware:
    """Build and start the firmware on a pty pair.

    The firmware holds one end. ``give_port=False`` (PIL): we keep the master fd.
    ``give_port=True`` (HIL over a pty): the firmware holds the master and ``port`` is
    the slave's path for pyserial, exactly as a USB serial device would be opened."""
    exe = build_firmware(pkg, build_dir, boot_config)
    master, slave = os.openpty()
    tty.setraw(slave)
    ours, theirs = (slave, master) if give_port else (master, slave)
    port = os.ttyname(slave)
    args = [str(exe), "--fd", str(theirs), "--ts", repr(ts), "--watchdog-periods",
            str(watchdog_periods)] + (["--realtime"] if realtime else [])
    try:
        proc = subprocess.Popen(args, pass_fds=[theirs], preexec_fn=parent_watch(),
                                stdin=subprocess.DEVNULL,
                                stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    except OSError as exc:
        raise RunnerError(f"cannot start the host firmware {exe}: {exc}") from exc
    os.close(theirs)
    # with give_port we still hold the slave open: a pty master whose slave is closed by
    # everyone reads EIO, and the firmware would take that for the end of the link
    return HostFirmware(proc=proc, fd=ours, port=port)
