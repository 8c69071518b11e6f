"""An RFC 2217 server for the tests: pyserial's examples/rfc2217_server.py
in a thread. One TCP client at a time; its bytes go to a serial port (a pty
the emulated robot holds the far side of) through serial.rfc2217.PortManager,
which also applies the client's baud rate and modem lines to the port."""

from __future__ import annotations

import select
import socket
import threading

import serial
import serial.rfc2217


class PtyPort(serial.Serial):
    """A pty has no modem lines (their ioctls fail with ENOTTY): this port
    keeps the output levels the client asked for, for the test to read, and
    reads every input line as inactive, as a cable with only RX, TX and
    ground does."""

    cts = dsr = ri = cd = property(lambda self: False)

    def _update_dtr_state(self) -> None:
        self.dtr_levels.append(self._dtr_state)

    def _update_rts_state(self) -> None:
        self.rts_levels.append(self._rts_state)

    def __init__(self, *args, **kwargs) -> None:
        self.dtr_levels: list[bool] = []
        self.rts_levels: list[bool] = []
        super().__init__(*args, **kwargs)


class Rfc2217Server:
    def __init__(self, port: serial.Serial) -> None:
        self.serial = port
        self.listener = socket.create_server(("127.0.0.1", 0))
        self.url = f"rfc2217://127.0.0.1:{self.listener.getsockname()[1]}"
        self.alive = True
        self.lock = threading.Lock()
        self.sock: socket.socket | None = None
        self.manager: serial.rfc2217.PortManager | None = None
        self.thread = threading.Thread(target=self._serve, name="test-rfc2217", daemon=True)

    def start(self) -> Rfc2217Server:
        self.thread.start()
        return self

    def stop(self) -> None:
        self.alive = False
        if self.sock is not None:
            self.sock.shutdown(socket.SHUT_RDWR)
        self.thread.join(timeout=5)
        self.listener.close()

    def write(self, data: bytes) -> None:
        """PortManager's connection: what it sends the client."""
        with self.lock:
            self.sock.sendall(data)

    def _serve(self) -> None:
        while self.alive:
            if not select.select([self.listener], [], [], 0.05)[0]:
                continue
            self.sock, _ = self.listener.accept()
            self.sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            self.manager = serial.rfc2217.PortManager(self.serial, self)
            done = threading.Event()
            reader = threading.Thread(target=self._port_to_client, args=(done,), daemon=True)
            reader.start()
            self._client_to_port()
            done.set()
            reader.join(timeout=5)
            self.sock.close()
            self.sock = None

    def _port_to_client(self, done: threading.Event) -> None:
        while not done.is_set():
            data = self.serial.read(self.serial.in_waiting or 1)
            if data:
                try:
                    self.write(b"".join(self.manager.escape(data)))
                except OSError:
                    return

    def _client_to_port(self) -> None:
        while True:
            try:
                data = self.sock.recv(4096)
            except OSError:
                return
            if not data:
                return
            self.serial.write(b"".join(self.manager.filter(data)))
