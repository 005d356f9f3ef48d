"""ATI Nano17 through a Net F/T box: RDT (raw data transfer) over UDP.

Request (8 bytes, big-endian): u16 0x1234, u16 command, u32 sample count (0: endless).
Record (36 bytes, big-endian): u32 rdt_sequence, u32 ft_sequence, u32 status, i32 Fx Fy Fz Tx
Ty Tz in counts. Counts per newton and per newton-metre come from the box's own calibration
(netftapi2.xml: cfgcpf, cfgcpt), never from code.
"""

from __future__ import annotations

import socket
import struct
import urllib.request
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ...errors import DeviceError
from ..ports import ForceSample

RDT_PORT = 49152
RDT_HEADER = 0x1234
CMD_STOP, CMD_START, CMD_BIAS = 0x0000, 0x0002, 0x0042
RECORD = struct.Struct(">III6i")


def request(command: int, count: int = 0) -> bytes:
    return struct.pack(">HHI", RDT_HEADER, command, count)


@dataclass(frozen=True)
class Calibration:
    counts_per_force: float
    counts_per_torque: float


def read_calibration(source: str) -> Calibration:
    """From netftapi2.xml: a file path, or the box's URL (http://<box>/netftapi2.xml)."""
    try:
        if source.startswith(("http://", "https://")):
            with urllib.request.urlopen(source, timeout=2.0) as r:
                text = r.read().decode()
        else:
            text = Path(source).read_text()
        root = ET.fromstring(text)
        cpf, cpt = root.findtext("cfgcpf"), root.findtext("cfgcpt")
        if cpf is None or cpt is None:
            raise ValueError("no cfgcpf/cfgcpt in it")
        return Calibration(float(cpf), float(cpt))
    except (OSError, ValueError, ET.ParseError) as exc:
        raise DeviceError(f"Net F/T calibration from {source}: {exc}") from None


class NetFT:
    """The ForceSensor port on a Net F/T box."""

    def __init__(self, host: str, calibration: Calibration, port: int = RDT_PORT, timeout_s: float = 0.5):
        self.address = (host, port)
        self.cal = calibration
        self.timeout_s = timeout_s
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.settimeout(timeout_s)
        self.streaming = False
        self.last_sequence: int | None = None
        self.lost = 0  # datagrams missing from the rdt sequence
        self.status = 0  # the last record's status word (0: healthy)
        self.records = 0

    def start(self) -> None:
        self._drain()  # records of an earlier stream still queued are not this stream's
        self.sock.sendto(request(CMD_START, 0), self.address)
        self.streaming = True
        self.last_sequence = None

    def _drain(self) -> None:
        self.sock.setblocking(False)
        try:
            while True:
                self.sock.recvfrom(1024)
        except (BlockingIOError, OSError):
            pass
        finally:
            self.sock.settimeout(self.timeout_s)

    def stop(self) -> None:
        if self.streaming:
            try:
                self.sock.sendto(request(CMD_STOP), self.address)
            except OSError:
                pass
            self.streaming = False

    def close(self) -> None:
        self.stop()
        self.sock.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def bias(self) -> None:
        """Software bias: the box zeroes its output at the present load."""
        self.sock.sendto(request(CMD_BIAS), self.address)

    def _record(self) -> tuple[int, int, int, np.ndarray]:
        try:
            data, _ = self.sock.recvfrom(1024)
        except socket.timeout:
            self.stop()
            raise DeviceError(
                f"Net F/T at {self.address[0]}:{self.address[1]} sent nothing for {self.timeout_s:g} s"
            ) from None
        if len(data) != RECORD.size:
            raise DeviceError(f"Net F/T sent a {len(data)}-byte datagram, not a {RECORD.size}-byte RDT record")
        rdt, ft, status, *counts = RECORD.unpack(data)
        return rdt, ft, status, np.array(counts, float)

    def read(self) -> ForceSample:
        """The next record, in N and N m; gaps in the sequence are counted in `lost`, and a
        non-zero status word is an error (the box's own diagnosis)."""
        if not self.streaming:
            self.start()
        rdt, _, status, counts = self._record()
        if self.last_sequence is not None and rdt > self.last_sequence + 1:
            self.lost += rdt - self.last_sequence - 1
        self.last_sequence = rdt
        self.records += 1
        self.status = status
        if status:
            self.stop()
            raise DeviceError(
                f"Net F/T status 0x{status:08X} (see the box's status word description); streaming stopped"
            )
        return ForceSample(float(rdt), counts[:3] / self.cal.counts_per_force, counts[3:] / self.cal.counts_per_torque)
