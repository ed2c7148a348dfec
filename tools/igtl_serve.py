#!/usr/bin/env python3
"""Stream synthetic B-mode frames from a pyigtl OpenIGTLinkServer (a real, independent
OpenIGTLink peer for tests and demos).

    .venv/bin/python tools/igtl_serve.py --port 18944 [--rate 20] [--duration 10]

Frame n (n = 0, 1, ...) is uint8, ``--cols`` scan lines (i) by ``--rows`` samples (j), sent as
a (1, rows, cols) array with pixel (j, i) = (16 j + i + n) mod 256, device name "Probe" and
timestamp 1700000000 + n / 8 s (exact in the 2^-32 fraction), so a receiver can check every
pixel. Frames are sent only while a client is connected; the process exits after --duration.

With --answer-in-client-version the server behaves as PLUS does: it sends header version 1
and no metadata until the client has sent it a version-2 message, then version 2 with the
metadata entry ``ContactusPeer = v2``. It prints ``client sent <TYPE> v<N>`` for every
message the client sends (parsed by pyigtl's own header parser).
"""

import argparse
import sys
import time

import numpy as np
import pyigtl

BASE_TS = 1700000000.0


def frame(n, rows, cols):
    j = np.arange(rows, dtype=np.int64).reshape(rows, 1)
    i = np.arange(cols, dtype=np.int64).reshape(1, cols)
    return ((16 * j + i + n) % 256).astype(np.uint8).reshape(1, rows, cols)


class RecordingServer(pyigtl.OpenIGTLinkServer):
    """A pyigtl server that notes the header version and type of every message a client sends
    (pyigtl drops message types it does not know, such as STATUS, after reading them)."""

    client_version = 1

    def _receive_message_from_socket(self, ssocket):
        header = b""
        while len(header) < pyigtl.MessageBase.IGTL_HEADER_SIZE:
            try:
                chunk = ssocket.recv(pyigtl.MessageBase.IGTL_HEADER_SIZE - len(header))
            except TimeoutError:
                if not header:
                    return False
                continue
            if not chunk:
                return False
            header += chunk
        fields = pyigtl.MessageBase.parse_header(header)
        body = b""
        while len(body) < fields["body_size"]:
            try:
                chunk = ssocket.recv(fields["body_size"] - len(body))
            except TimeoutError:
                continue
            if not chunk:
                return False
            body += chunk
        print(f"client sent {fields['message_type']} v{fields['header_version']}", flush=True)
        self.client_version = max(self.client_version, fields["header_version"])
        return True


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--port", type=int, default=18944)
    ap.add_argument("--rate", type=float, default=20.0)
    ap.add_argument("--duration", type=float, default=10.0)
    ap.add_argument("--rows", type=int, default=16)
    ap.add_argument("--cols", type=int, default=32)
    ap.add_argument("--answer-in-client-version", action="store_true")
    args = ap.parse_args()
    if args.answer_in_client_version:
        server = RecordingServer(port=args.port, local_server=True)
    else:
        server = pyigtl.OpenIGTLinkServer(port=args.port, local_server=True)
    print(f"serving on 127.0.0.1:{args.port}", flush=True)
    end = time.time() + args.duration
    n = 0
    while time.time() < end:
        if server.is_connected():
            msg = pyigtl.ImageMessage(frame(n, args.rows, args.cols), timestamp=BASE_TS + n / 8.0,
                                      device_name="Probe")
            if getattr(server, "client_version", 1) >= 2:
                msg.header_version = 2
                # Spacing in metadata, as senders of fixed-size frames put it (the image's
                # own matrix stays pyigtl's identity: 1 mm).
                msg.metadata = {"ContactusPeer": "v2", "Spacing": "0.25 0.125 1"}
            server.send_message(msg, wait=False)
            n += 1
        time.sleep(1.0 / args.rate)
    server.stop()
    return 0


if __name__ == "__main__":
    sys.exit(main())
