"""Byte transports on asyncio for the endpoints of :mod:`eso_offboard.link.endpoint`.

Every transport delivers received bytes to ``on_bytes(data)`` from the event loop (no thread,
no blocking call) and sends with :meth:`Transport.send`, which never blocks either: UDP and TCP
go through asyncio's buffers, serial writes are non-blocking with a bounded backlog (bytes beyond
it are dropped and counted, a setpoint that cannot go out now is worthless later anyway).

``udpin`` replies to the sender of the latest datagram, as PX4 and MAVSDK do.
"""

from __future__ import annotations

import asyncio
import logging
import os
from collections.abc import Callable

from eso_offboard.link.endpoint import Endpoint

log = logging.getLogger(__name__)

OnBytes = Callable[[bytes], None]
MAX_WRITE_BACKLOG_BYTES = 16_384


class Transport:
    """Common interface: ``send(data)``, ``close()``, counters."""

    def __init__(self, on_bytes: OnBytes) -> None:
        self.on_bytes = on_bytes
        self.bytes_in = 0
        self.bytes_out = 0
        self.dropped_out = 0
        self.local_address: tuple[str, int] | None = None

    def send(self, data: bytes) -> None:  # pragma: no cover - interface
        raise NotImplementedError

    def close(self) -> None:  # pragma: no cover - interface
        raise NotImplementedError

    def _deliver(self, data: bytes) -> None:
        self.bytes_in += len(data)
        try:
            self.on_bytes(data)
        except Exception:  # a bug in a consumer must not kill the transport
            log.exception("receive handler failed")


class _UdpProtocol(asyncio.DatagramProtocol):
    def __init__(self, owner: UdpTransport) -> None:
        self.owner = owner

    def datagram_received(self, data: bytes, addr: tuple[str, int]) -> None:
        if self.owner.learn_peer:
            self.owner.peer = addr
        self.owner._deliver(data)

    def error_received(self, exc: Exception) -> None:
        log.debug("udp error: %s", exc)


class UdpTransport(Transport):
    def __init__(self, on_bytes: OnBytes, peer: tuple[str, int] | None, learn_peer: bool) -> None:
        super().__init__(on_bytes)
        self.peer = peer
        self.learn_peer = learn_peer
        self._t: asyncio.DatagramTransport | None = None

    def send(self, data: bytes) -> None:
        if self._t is None or self.peer is None or self._t.is_closing():
            self.dropped_out += len(data)
            return
        self._t.sendto(data, self.peer)
        self.bytes_out += len(data)

    def close(self) -> None:
        if self._t is not None:
            self._t.close()


class _TcpProtocol(asyncio.Protocol):
    def __init__(self, owner: TcpTransport) -> None:
        self.owner = owner

    def connection_made(self, transport: asyncio.BaseTransport) -> None:
        if self.owner._t is not None:
            self.owner._t.close()  # one client at a time: the newest wins
        self.owner._t = transport  # type: ignore[assignment]

    def data_received(self, data: bytes) -> None:
        self.owner._deliver(data)

    def connection_lost(self, exc: Exception | None) -> None:
        log.info("tcp connection lost: %s", exc)


class TcpTransport(Transport):
    def __init__(self, on_bytes: OnBytes) -> None:
        super().__init__(on_bytes)
        self._t: asyncio.Transport | None = None
        self._server: asyncio.base_events.Server | None = None

    def send(self, data: bytes) -> None:
        if self._t is None or self._t.is_closing():
            self.dropped_out += len(data)
            return
        self._t.write(data)
        self.bytes_out += len(data)

    def close(self) -> None:
        if self._t is not None:
            self._t.close()
        if self._server is not None:
            self._server.close()


class SerialTransport(Transport):
    """A POSIX serial port in raw mode, read with ``loop.add_reader`` (no pyserial needed)."""

    def __init__(self, on_bytes: OnBytes, device: str, baud: int) -> None:
        super().__init__(on_bytes)
        import termios
        import tty

        speed = getattr(termios, f"B{baud}", None)
        if speed is None:
            raise ValueError(f"serial://{device}:{baud}: baud rate {baud} not supported by termios")
        self.fd = os.open(device, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)
        tty.setraw(self.fd)
        attrs = termios.tcgetattr(self.fd)
        attrs[4] = attrs[5] = speed
        termios.tcsetattr(self.fd, termios.TCSANOW, attrs)
        self._backlog = bytearray()
        self._loop = asyncio.get_running_loop()
        self._loop.add_reader(self.fd, self._readable)

    def _readable(self) -> None:
        try:
            data = os.read(self.fd, 4096)
        except BlockingIOError:
            return
        if data:
            self._deliver(data)

    def _writable(self) -> None:
        try:
            n = os.write(self.fd, self._backlog)
        except BlockingIOError:
            return
        del self._backlog[:n]
        if not self._backlog:
            self._loop.remove_writer(self.fd)

    def send(self, data: bytes) -> None:
        if self._backlog:
            if len(self._backlog) + len(data) > MAX_WRITE_BACKLOG_BYTES:
                self.dropped_out += len(data)
                return
            self._backlog.extend(data)
            return
        try:
            n = os.write(self.fd, data)
        except BlockingIOError:
            n = 0
        self.bytes_out += n
        if n < len(data):
            self._backlog.extend(data[n:])
            self._loop.add_writer(self.fd, self._writable)

    def close(self) -> None:
        self._loop.remove_reader(self.fd)
        self._loop.remove_writer(self.fd)
        os.close(self.fd)


async def open_transport(endpoint: Endpoint, on_bytes: OnBytes) -> Transport:
    """Open ``endpoint``; bytes received go to ``on_bytes``."""
    loop = asyncio.get_running_loop()
    if endpoint.scheme in ("udpin", "udpout"):
        inbound = endpoint.scheme == "udpin"
        udp = UdpTransport(on_bytes, None if inbound else (endpoint.host, endpoint.port), learn_peer=inbound)
        local = (endpoint.host, endpoint.port) if inbound else ("0.0.0.0", 0)
        t, _ = await loop.create_datagram_endpoint(lambda: _UdpProtocol(udp), local_addr=local)
        udp._t = t
        udp.local_address = t.get_extra_info("sockname")[:2]
        return udp
    if endpoint.scheme == "tcpout":
        tcp = TcpTransport(on_bytes)
        t, _ = await loop.create_connection(lambda: _TcpProtocol(tcp), endpoint.host, endpoint.port)
        tcp.local_address = t.get_extra_info("sockname")[:2]
        return tcp
    if endpoint.scheme == "tcpin":
        tcp = TcpTransport(on_bytes)
        tcp._server = await loop.create_server(lambda: _TcpProtocol(tcp), endpoint.host, endpoint.port)
        tcp.local_address = tcp._server.sockets[0].getsockname()[:2]
        return tcp
    if endpoint.scheme == "serial":
        return SerialTransport(on_bytes, endpoint.device, endpoint.baud)
    raise ValueError(f"unsupported endpoint {endpoint}")
