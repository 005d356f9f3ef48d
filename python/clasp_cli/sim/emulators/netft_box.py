"""A Net F/T box on a loopback UDP port: RDT streaming of a force source, the software bias,
lost datagrams and a box that falls silent on demand, and its netftapi2.xml."""

from __future__ import annotations

import socket
import struct
import threading
import time
from pathlib import Path
from typing import Callable

import numpy as np

from ...devices.hw.netft import CMD_BIAS, CMD_START, CMD_STOP, RDT_HEADER, RECORD

# A Nano17's typical calibration (SI-12-0.12): counts per N and per N mm x 1000.
COUNTS_PER_FORCE, COUNTS_PER_TORQUE = 1_000_000.0, 1_000_000.0


class NetFTBox:
    def __init__(
        self,
        source: Callable[[], np.ndarray],
        rate_hz: float = 1000.0,
        counts_per_force: float = COUNTS_PER_FORCE,
        counts_per_torque: float = COUNTS_PER_TORQUE,
    ):
        """`source()` gives the present wrench (Fx Fy Fz Tx Ty Tz, N and N m)."""
        self.source, self.period = source, 1.0 / rate_hz
        self.cpf, self.cpt = counts_per_force, counts_per_torque
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.settimeout(0.01)
        self.host, self.port = self.sock.getsockname()
        self.drop_every = 0  # drop every n-th record (lost datagrams)
        self.silent = False
        self.status = 0
        self.offset = np.zeros(6)
        self._client = None
        self._remaining = 0  # records left to send; -1 endless
        self._rdt = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._serve, daemon=True)
        self._thread.start()

    def netftapi2_xml(self, folder: Path) -> Path:
        path = Path(folder) / "netftapi2.xml"
        path.write_text(
            f"<netft><cfgcpf>{self.cpf:g}</cfgcpf><cfgcpt>{self.cpt:g}</cfgcpt>"
            "<cfgfu>2</cfgfu><cfgtu>3</cfgtu></netft>\n"
        )
        return path

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=1.0)
        self.sock.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def _serve(self) -> None:
        next_t = time.monotonic()
        while not self._stop.is_set():
            try:
                data, client = self.sock.recvfrom(64)
                if len(data) == 8:
                    header, command, count = struct.unpack(">HHI", data)
                    if header == RDT_HEADER:
                        if command == CMD_START:
                            self._client, self._remaining = client, (count or -1)
                        elif command == CMD_STOP:
                            self._remaining = 0
                        elif command == CMD_BIAS:
                            self.offset = np.asarray(self.source(), float).copy()
            except socket.timeout:
                pass
            except OSError:
                return
            now = time.monotonic()
            while self._remaining and now >= next_t:
                self._send()
                next_t += self.period
            if not self._remaining:
                next_t = now

    def _send(self) -> None:
        self._rdt += 1
        if self._remaining > 0:
            self._remaining -= 1
        if self.silent or (self.drop_every and self._rdt % self.drop_every == 0):
            return
        w = np.asarray(self.source(), float) - self.offset
        counts = np.concatenate([w[:3] * self.cpf, w[3:] * self.cpt]).round().astype(int)
        self.sock.sendto(RECORD.pack(self._rdt, self._rdt, self.status, *counts), self._client)
