"""Shared by the viewer's tests: starts `nyqvol view` as a child, reads its address, and decodes
PNG images (8-bit RGB or RGBA, any filter) without third-party modules."""
import os
import signal
import struct
import subprocess
import sys
import threading
import zlib


class Viewer:
    """`nyqvol view VOLUME --no-open --port 0 ARGS...`, its address read from the first line of stdout."""

    def __init__(self, cli, volume, *args):
        self.process = subprocess.Popen([cli, "view", volume, "--no-open", "--port", "0", *args],
                                        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        self.stderr = []
        line = self.process.stdout.readline().strip()
        threading.Thread(target=self._drain, daemon=True).start()
        if not line.startswith("http://"):
            self.process.kill()
            raise RuntimeError("nyqvol view printed %r first, not an address: %s" % (line, self.process.stderr.read()))
        self.url = line
        rest = line[len("http://"):]
        self.hostport, _, path = rest.partition("/")
        self.host, _, port = self.hostport.partition(":")
        self.port = int(port)
        self.token = path.strip("/")

    def _drain(self):
        for line in self.process.stderr:
            self.stderr.append(line)

    def stop(self, timeout=15):
        """SIGINT, then the exit status (the process is killed if it does not end in time)."""
        if self.process.poll() is None:
            self.process.send_signal(signal.SIGINT)
        try:
            return self.process.wait(timeout)
        except subprocess.TimeoutExpired:
            self.process.kill()
            self.process.wait()
            raise


def paeth(a, b, c):
    p = a + b - c
    pa, pb, pc = abs(p - a), abs(p - b), abs(p - c)
    if pa <= pb and pa <= pc:
        return a
    return b if pb <= pc else c


def decode_png(data):
    """(width, height, channels, rows of bytes) of an 8-bit RGB or RGBA PNG."""
    if data[:8] != b"\x89PNG\r\n\x1a\n":
        raise ValueError("not a PNG")
    at, idat, header = 8, b"", None
    while at < len(data):
        length, kind = struct.unpack(">I4s", data[at:at + 8])
        body = data[at + 8:at + 8 + length]
        if zlib.crc32(kind + body) != struct.unpack(">I", data[at + 8 + length:at + 12 + length])[0]:
            raise ValueError("bad CRC in chunk %r" % kind)
        if kind == b"IHDR":
            header = struct.unpack(">IIBBBBB", body)
        elif kind == b"IDAT":
            idat += body
        at += 12 + length
    width, height, depth, colour = header[0], header[1], header[2], header[3]
    if depth != 8 or colour not in (2, 6):
        raise ValueError("only 8-bit RGB or RGBA PNGs are decoded here")
    channels = 4 if colour == 6 else 3
    raw, stride, rows, previous = zlib.decompress(idat), width * channels, [], bytearray(width * channels)
    for y in range(height):
        kind, line = raw[y * (stride + 1)], bytearray(raw[y * (stride + 1) + 1:(y + 1) * (stride + 1)])
        for i in range(stride):
            a = line[i - channels] if i >= channels else 0
            b, c = previous[i], previous[i - channels] if i >= channels else 0
            line[i] = (line[i] + (0, a, b, (a + b) // 2, paeth(a, b, c))[kind]) & 255
        rows.append(bytes(line))
        previous = line
    return width, height, channels, rows


def report(failures):
    for f in failures:
        print("FAILED:", f)
    sys.exit(1 if failures else 0)
