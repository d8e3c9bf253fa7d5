"""Byte links both ends can use: pyserial ports (device paths, URLs), pseudo-terminal masters,
and a fault-injecting wrapper for the tests of corrupted traffic.

Anything with `read(size) -> bytes` (returning early after its timeout), `write(data)` and
`close()` is a `Port`; a pyserial `Serial` is one.
"""

from __future__ import annotations

import contextlib
import os
import select
import tty
from collections.abc import Callable
from typing import Any, Protocol

from alecsys_net.errors import AlecsysError


class Port(Protocol):
    def read(self, size: int = 1) -> bytes: ...

    def write(self, data: bytes) -> int | None: ...

    def close(self) -> None: ...


class PortError(AlecsysError):
    """A serial port that cannot be opened (no such device, a bad URL, no permission)."""


def open_serial(url: str, timeout: float = 0.02) -> Port:
    """A device path (/dev/ttyUSB0, /dev/pts/3) or a pyserial URL (loop://, socket://...)."""
    import serial

    try:
        return SerialPort(serial.serial_for_url(url, baudrate=115200, timeout=timeout))
    except (serial.SerialException, ValueError) as err:
        raise PortError(f"cannot open serial port {url!r}: {err}") from None


class SerialPort:
    """A pyserial port that returns whatever has arrived (at least one byte, or nothing after
    the timeout) instead of waiting for `size` bytes."""

    def __init__(self, serial_port: Any) -> None:
        self.serial = serial_port

    def read(self, size: int = 1) -> bytes:
        waiting = int(self.serial.in_waiting)
        data: bytes = self.serial.read(min(size, waiting) if waiting else 1)
        return data

    def write(self, data: bytes) -> int:
        n: int | None = self.serial.write(data)
        self.serial.flush()
        return len(data) if n is None else n

    def close(self) -> None:
        self.serial.close()


class PtyPort:
    """The master end of a new pseudo-terminal; `path` is the slave device the host opens.

    The slave is put in raw mode and kept open here, so the line discipline neither echoes nor
    edits bytes before the host opens it, and the master never sees EIO while the host
    reconnects.
    """

    def __init__(self, timeout: float = 0.02) -> None:
        self.master, self._slave = os.openpty()
        tty.setraw(self._slave)
        self.path = os.ttyname(self._slave)
        self.timeout = timeout

    def read(self, size: int = 1) -> bytes:
        ready, _, _ = select.select([self.master], [], [], self.timeout)
        if not ready:
            return b""
        try:
            return os.read(self.master, max(1, size))
        except OSError:
            return b""

    def write(self, data: bytes) -> int:
        view = memoryview(data)
        while view:
            n = os.write(self.master, view)
            view = view[n:]
        return len(data)

    def close(self) -> None:
        for fd in (self.master, self._slave):
            with contextlib.suppress(OSError):
                os.close(fd)


Fault = Callable[[int, bytes], bytes]
"""(index of the write on this port, the bytes) -> the bytes that reach the line."""


class FaultyPort:
    """Wraps a port and passes every write through `on_write` (drop: return b"", corrupt,
    truncate, prepend garbage...); reads pass through untouched.  Wrap both ends to spoil
    requests and replies."""

    def __init__(self, inner: Port, on_write: Fault) -> None:
        self.inner = inner
        self.on_write = on_write
        self.writes = 0

    def read(self, size: int = 1) -> bytes:
        return self.inner.read(size)

    def write(self, data: bytes) -> int:
        out = self.on_write(self.writes, bytes(data))
        self.writes += 1
        if out:
            self.inner.write(out)
        return len(data)

    def close(self) -> None:
        self.inner.close()
