"""The loopback camera stream between ``skysentry sim-vehicle`` and ``skysentry watch`` (docs/onboard.md §3).

``sim-vehicle --video tcp:HOST:PORT`` serves its rendered camera on a TCP socket; ``watch tcp:HOST:PORT``
connects to it. Each frame is a 28-byte little-endian header followed by the pixels::

    magic  4 s   b"SSFR"
    index  u64   frame number (from 0)
    t      f64   capture time [s] on the vehicle's clock (= ATTITUDE.time_boot_ms / 1000)
    height u16   rows (0 with width 0: end of stream)
    width  u16   columns
    bpp    u8    bytes per pixel (1: 8-bit grey)
    flags  u8    bit 0: lock-step — the client answers the frame with its index (u64) once processed
    pad    2 x

By default the server behaves like a camera: it never waits for a slow client. One sender thread per
client sends the newest frame; a frame replaced before it was sent is counted in
:attr:`FrameStreamServer.dropped`. With ``lockstep=True`` (SIL lock-step, as PX4 SITL runs its simulator
in lock-step with the flight stack) :meth:`FrameStreamServer.send` waits until the client has processed
the frame, so no frame is dropped and the simulation slows down to the client's pace.
"""

from __future__ import annotations

import contextlib
import socket
import struct
import threading
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..errors import InputError, InvalidValueError

__all__ = ["ACK", "HEADER", "LOCKSTEP", "MAGIC", "FrameStreamServer", "parse_hostport", "read_frame"]

MAGIC = b"SSFR"
HEADER = struct.Struct("<4sQdHHBB2x")
ACK = struct.Struct("<Q")
LOCKSTEP = 1


def parse_hostport(text: str, *, option: str) -> tuple[str, int]:
    """``tcp:HOST:PORT`` (or ``HOST:PORT``) → (host, port); errors name ``option``."""
    body = text[4:] if text.startswith("tcp:") else text
    host, sep, port = body.rpartition(":")
    if not sep or not host:
        raise InvalidValueError(f"{option}: expected tcp:HOST:PORT, got {text!r}")
    try:
        p = int(port)
    except ValueError:
        raise InvalidValueError(f"{option}: port is not a number in {text!r}") from None
    if not 0 <= p <= 65535:
        raise InvalidValueError(f"{option}: port must be in [0, 65535], got {p}")
    return host, p


def _recv_exact(sock: socket.socket, n: int) -> bytes | None:
    buf = bytearray()
    while len(buf) < n:
        chunk = sock.recv(n - len(buf))
        if not chunk:
            return None
        buf += chunk
    return bytes(buf)


def read_frame(sock: socket.socket) -> tuple[int, float, NDArray[np.uint8], int] | None:
    """Read one frame ``(index, t, image, flags)``; None at the end-of-stream marker.

    Raises :class:`ConnectionError` when the peer goes away mid-stream and :class:`InputError` on a
    malformed header.
    """
    head = _recv_exact(sock, HEADER.size)
    if head is None:
        raise ConnectionError("camera stream closed without an end marker")
    magic, index, t, h, w, bpp, flags = HEADER.unpack(head)
    if magic != MAGIC:
        raise InputError(f"camera stream: bad frame header (magic {magic!r}, expected {MAGIC!r})")
    if h == 0 and w == 0:
        return None
    if bpp != 1 or h < 1 or w < 1:
        raise InputError(f"camera stream: unsupported frame {h}x{w} with {bpp} byte(s) per pixel")
    data = _recv_exact(sock, h * w)
    if data is None:
        raise ConnectionError("camera stream closed in the middle of a frame")
    return int(index), float(t), np.frombuffer(data, dtype=np.uint8).reshape(h, w), int(flags)


class FrameStreamServer:
    """Serve frames on ``host:port`` to one client at a time (module docstring).

    Parameters
    ----------
    host, port : str, int
        Address to listen on (port 0: any free port, see :attr:`port`).
    lockstep : bool
        Wait for the client's acknowledgement of every frame (module docstring), at most
        ``ack_timeout`` seconds (then counted in :attr:`ack_timeouts` and continued).
    """

    def __init__(self, host: str, port: int, *, lockstep: bool = False, ack_timeout: float = 10.0) -> None:
        try:
            self._sock = socket.create_server((host, port), reuse_port=False)
        except OSError as exc:
            raise InputError(f"--video tcp:{host}:{port}: cannot listen ({exc.strerror or exc})") from None
        self._sock.settimeout(0.2)
        self.host = host
        self.port = int(self._sock.getsockname()[1])
        self.lockstep = bool(lockstep)
        self.ack_timeout = float(ack_timeout)
        self.ack_timeouts = 0
        self.sent = 0
        self.dropped = 0
        self.clients = 0
        self._cond = threading.Condition()
        self._pending: bytes | None = None
        self._client: socket.socket | None = None
        self._closing = False
        self._accept = threading.Thread(target=self._accept_loop, name="frame-stream-accept", daemon=True)
        self._accept.start()
        self._sender = threading.Thread(target=self._send_loop, name="frame-stream-send", daemon=True)
        self._sender.start()

    @property
    def connected(self) -> bool:
        return self._client is not None

    def _accept_loop(self) -> None:
        while not self._closing:
            try:
                conn, _ = self._sock.accept()
            except TimeoutError:
                continue
            except OSError:
                return
            conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            with self._cond:
                old, self._client = self._client, conn
                self.clients += 1
                self._cond.notify_all()
            if old is not None:
                with contextlib.suppress(OSError):
                    old.close()

    def _send_loop(self) -> None:
        while True:
            with self._cond:
                while not self._closing and (self._pending is None or self._client is None):
                    self._cond.wait(0.2)
                if self._pending is None or self._client is None:
                    if self._closing:
                        return
                    continue
                data, self._pending = self._pending, None
                client = self._client
            try:
                client.sendall(data)
                self.sent += 1
            except OSError:
                with self._cond:
                    if self._client is client:
                        self._client = None
                with contextlib.suppress(OSError):
                    client.close()

    def send(self, index: int, t: float, image: NDArray[Any]) -> None:
        """Offer frame ``index`` taken at ``t`` [s] (8-bit grey, 2-D); replaces an unsent one."""
        img = np.ascontiguousarray(image)
        if img.ndim != 2 or img.dtype != np.uint8:
            raise InvalidValueError(f"frame: expected a 2-D uint8 image, got {img.dtype} {img.shape}")
        flags = LOCKSTEP if self.lockstep else 0
        data = HEADER.pack(MAGIC, int(index), float(t), img.shape[0], img.shape[1], 1, flags) + img.tobytes()
        if self.lockstep:
            self._send_locked(int(index), data)
            return
        with self._cond:
            if self._client is None:
                self.dropped += 1
                return
            if self._pending is not None:
                self.dropped += 1
            self._pending = data
            self._cond.notify_all()

    def _send_locked(self, index: int, data: bytes) -> None:
        client = self._client
        if client is None:
            self.dropped += 1
            return
        try:
            client.sendall(data)
            self.sent += 1
            client.settimeout(self.ack_timeout)
            while True:
                ack = b""
                while len(ack) < ACK.size:
                    chunk = client.recv(ACK.size - len(ack))
                    if not chunk:
                        raise ConnectionError("client closed")
                    ack += chunk
                if ACK.unpack(ack)[0] >= index:
                    break
        except TimeoutError:
            self.ack_timeouts += 1
        except OSError:
            with self._cond:
                if self._client is client:
                    self._client = None
            with contextlib.suppress(OSError):
                client.close()
        finally:
            with contextlib.suppress(OSError):
                client.settimeout(None)

    def close(self, *, flush_s: float = 1.0) -> None:
        """Send the end-of-stream marker (after the pending frame, waiting up to ``flush_s``) and stop."""
        end = HEADER.pack(MAGIC, 0, 0.0, 0, 0, 0, 0)
        with self._cond:
            self._cond.wait_for(lambda: self._pending is None or self._client is None, timeout=flush_s)
            client = self._client
            self._closing = True
            self._cond.notify_all()
        self._sender.join(timeout=flush_s)
        if client is not None:
            with contextlib.suppress(OSError):
                client.sendall(end)
                client.shutdown(socket.SHUT_RDWR)
            with contextlib.suppress(OSError):
                client.close()
        with contextlib.suppress(OSError):
            self._sock.close()
        self._accept.join(timeout=1.0)
