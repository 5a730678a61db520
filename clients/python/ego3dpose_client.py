#!/usr/bin/env python3
"""Watch the poses an ego3dposed daemon streams (docs/protocol.md).

Standard library only. Speaks both TCP encodings: the binary protocol (default port 7450) and
JSON lines (default port 7451); each message's encoding is recognised by its first byte, so
--format can switch a connection from one to the other.

    python3 ego3dpose_client.py                      # binary, 127.0.0.1:7450
    python3 ego3dpose_client.py --port 7451          # JSON lines
    python3 ego3dpose_client.py --format json --rate 5 --count 20 --joints
"""

import argparse
import json
import math
import signal
import socket
import struct
import sys
import time

MAGIC = b"E3DP"
PROTOCOL_VERSION = 1
HEADER = struct.Struct("<4sHHI")  # magic, version, type, payload length
MAX_PAYLOAD = 64 * 1024

HELLO, POSE, STATUS, PONG, ERROR, SUBSCRIBE, PING = 1, 2, 3, 4, 5, 16, 17
POSE_STRUCT = struct.Struct("<Q5qfBBBx48f42f")
# Appended in revision 1: per-joint confidence and expected error (mm), down in the joints' axes.
POSE_APPENDED = struct.Struct("<16f16f3f")
STATUS_STRUCT = struct.Struct("<q4dIHH")
FORMATS = {"binary": 1, "json": 2}


class ProtocolError(Exception):
    pass


class Reader:
    """Reads the byte stream and yields messages as dicts shaped like the JSON encoding."""

    def __init__(self, sock):
        self.sock = sock
        self.buf = b""

    def _fill(self):
        chunk = self.sock.recv(65536)
        if not chunk:
            raise EOFError("the server closed the connection")
        self.buf += chunk

    def _take(self, n):
        while len(self.buf) < n:
            self._fill()
        out, self.buf = self.buf[:n], self.buf[n:]
        return out

    def next(self):
        while True:
            while not self.buf:
                self._fill()
            first = self.buf[:1]
            if first in b" \t\r\n":
                self.buf = self.buf.lstrip(b" \t\r\n")
                continue
            if first == b"{":
                while b"\n" not in self.buf:
                    if len(self.buf) > MAX_PAYLOAD:
                        raise ProtocolError("JSON line too long")
                    self._fill()
                line, self.buf = self.buf.split(b"\n", 1)
                message = json.loads(line)
                message["_encoding"] = "json"
                return message
            magic, version, kind, length = HEADER.unpack(self._take(HEADER.size))
            if magic != MAGIC:
                raise ProtocolError("not an ego3dpose stream (magic %r)" % magic)
            if version != PROTOCOL_VERSION:
                raise ProtocolError("protocol version %d, this client speaks %d" % (version, PROTOCOL_VERSION))
            if length > MAX_PAYLOAD:
                raise ProtocolError("payload of %d bytes is over the limit" % length)
            message = decode_binary(kind, self._take(length))
            if message is not None:  # unknown types are skipped (forward compatibility)
                message["_encoding"] = "binary"
                return message


def _string(payload, at):
    (n,) = struct.unpack_from("<H", payload, at)
    at += 2
    return payload[at:at + n].decode("utf-8", "replace"), at + n


def _counters(payload, at, n):
    out = {}
    for _ in range(n):
        name, at = _string(payload, at)
        (out[name],) = struct.unpack_from("<Q", payload, at)
        at += 8
    return out, at


def decode_binary(kind, p):
    if kind == HELLO:
        version, joints, limbs, revision = struct.unpack_from("<4H", p, 0)
        at = 8
        fields = {}
        for key in ("server", "skeleton", "units", "frame", "clock"):
            fields[key], at = _string(p, at)
        joint_list = []
        for _ in range(joints):
            name, at = _string(p, at)
            (parent,) = struct.unpack_from("<h", p, at)
            at += 2
            joint_list.append({"name": name, "parent": parent})
        limb_list = [list(struct.unpack_from("<hh", p, at + 4 * i)) for i in range(limbs)]
        return dict(type="hello", protocol=version, revision=revision, joints=joint_list,
                    limbs=limb_list, **fields)
    if kind == POSE:
        v = POSE_STRUCT.unpack_from(p, 0)
        seq, cap, deq, pre, inf, pub, conf, valid, nj, nl = v[:10]
        floats = v[10:]
        if (nj, nl) != (16, 14):
            raise ProtocolError("pose with %d joints and %d limbs" % (nj, nl))
        joints = [list(floats[3 * i:3 * i + 3]) for i in range(16)]
        limbs = [list(floats[48 + 3 * i:48 + 3 * i + 3]) for i in range(14)]
        pose = {"type": "pose", "seq": seq, "t_capture_ns": cap, "t_dequeued_ns": deq,
                "t_preprocessed_ns": pre, "t_inferred_ns": inf, "t_published_ns": pub,
                "valid": bool(valid), "confidence": conf, "joints": joints,
                "limb_directions": limbs}
        if len(p) >= POSE_STRUCT.size + POSE_APPENDED.size:  # absent from servers before revision 1
            extra = [None if math.isnan(x) else x
                     for x in POSE_APPENDED.unpack_from(p, POSE_STRUCT.size)]
            pose["joint_confidence"] = extra[:16]
            pose["joint_error_mm"] = extra[16:32]
            pose["down"] = extra[32:35]
        return pose
    if kind == STATUS:
        t, fin, fout, p50, p99, clients, ndrops, _ = STATUS_STRUCT.unpack_from(p, 0)
        at = STATUS_STRUCT.size
        state, at = _string(p, at)
        source, at = _string(p, at)
        drops, at = _counters(p, at, ndrops)
        status = {"type": "status", "time_ns": t, "state": state, "source": source,
                  "frames_in_per_s": fin, "frames_out_per_s": fout, "latency_p50_ms": p50,
                  "latency_p99_ms": p99, "drops": drops, "clients": clients}
        # Appended counters, from servers that send them: the connections', then the IMU's.
        for key in ("connections", "imu"):
            if at + 2 > len(p):
                break
            (n,) = struct.unpack_from("<H", p, at)
            status[key], at = _counters(p, at + 2, n)
        if not status.get("imu"):
            status.pop("imu", None)
        return status
    if kind == PONG:
        token, t = struct.unpack_from("<Qq", p, 0)
        return {"type": "pong", "token": token, "time_ns": t}
    if kind == ERROR:
        (code,) = struct.unpack_from("<H", p, 0)
        text, _ = _string(p, 2)
        names = {1: "client_limit", 2: "bad_message", 3: "shutting_down"}
        return {"type": "error", "code": names.get(code, "unknown"), "message": text}
    return None


def subscribe_json(fmt, rate, status):
    message = {"type": "subscribe"}
    if fmt:
        message["format"] = fmt
    if rate is not None:
        message["max_rate_hz"] = rate
    if status is not None:
        message["status"] = status
    return (json.dumps(message) + "\n").encode()


def fmt_vec(v):
    return "(" + ", ".join("null" if x is None or (isinstance(x, float) and math.isnan(x))
                           else "%+.3f" % x for x in v) + ")"


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--host", default="127.0.0.1")
    ap.add_argument("--port", type=int, default=7450, help="7450 binary, 7451 JSON lines")
    ap.add_argument("--format", choices=sorted(FORMATS), help="ask the server for this encoding")
    ap.add_argument("--rate", type=float, help="at most this many poses per second (0 = all)")
    ap.add_argument("--no-status", action="store_true", help="do not receive status messages")
    ap.add_argument("--count", type=int, default=0, help="exit after this many poses (0 = run on)")
    ap.add_argument("--joints", action="store_true", help="print every joint of each pose")
    ap.add_argument("--raw", action="store_true", help="print each message as one JSON line")
    ap.add_argument("--timeout", type=float, default=10.0, help="seconds without data before giving up")
    args = ap.parse_args()
    # `... | head` closes our stdout: exit quietly like other command-line tools.
    signal.signal(signal.SIGPIPE, signal.SIG_DFL)

    try:
        sock = socket.create_connection((args.host, args.port), timeout=args.timeout)
    except OSError as e:
        print("cannot connect to %s:%d: %s" % (args.host, args.port, e), file=sys.stderr)
        return 2
    sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
    if args.format or args.rate is not None or args.no_status:
        sock.sendall(subscribe_json(args.format, args.rate, False if args.no_status else None))

    reader = Reader(sock)
    names = []
    poses = 0
    local = args.host in ("127.0.0.1", "localhost", "::1")
    try:
        while True:
            m = reader.next()
            if args.raw:
                print(json.dumps(m), flush=True)
            elif m["type"] == "hello":
                names = [j["name"] for j in m["joints"]]
                print("hello from %s (protocol %d revision %d, %s encoding): %d joints [%s], units %s" % (
                    m["server"], m["protocol"], m.get("revision", 0), m["_encoding"], len(names),
                    " ".join(names), m["units"]))
                print("  frame: %s" % m["frame"])
            elif m["type"] == "pose":
                # The daemon's clock is CLOCK_MONOTONIC; on the same host so is time.monotonic_ns().
                age = ("  age %.1f ms" % ((time.monotonic_ns() - m["t_capture_ns"]) / 1e6)
                       if local and m["t_capture_ns"] else "")
                head = fmt_vec(m["joints"][0])
                print("pose %d  %s conf %.2f%s  head %s m" % (
                    m["seq"], "valid  " if m["valid"] else "INVALID", m["confidence"] or 0.0, age, head),
                    flush=True)
                if args.joints:
                    confidence = m.get("joint_confidence") or [None] * 16
                    error = m.get("joint_error_mm") or [None] * 16
                    for name, p, c, e in zip(names or [str(i) for i in range(16)], m["joints"],
                                             confidence, error):
                        stated = ("  conf %.2f  expected error %3.0f mm" % (c, e)
                                  if c is not None and e is not None else "")
                        print("    %-12s %s%s" % (name, fmt_vec(p), stated))
            elif m["type"] == "status":
                drops = ", ".join("%s %d" % kv for kv in sorted(m["drops"].items())) or "none"
                print("status: %s, source %s, in %.1f/s, out %.1f/s, latency p50 %.1f ms p99 %.1f ms, "
                      "drops: %s, clients %d" % (m["state"], m["source"], m["frames_in_per_s"] or 0,
                                                  m["frames_out_per_s"] or 0, m["latency_p50_ms"] or 0,
                                                  m["latency_p99_ms"] or 0, drops, m["clients"]), flush=True)
                if m.get("imu"):
                    print("  imu: " + ", ".join("%s %d" % kv for kv in sorted(m["imu"].items())),
                          flush=True)
            elif m["type"] == "error":
                print("server: %s: %s" % (m["code"], m["message"]), file=sys.stderr)
                if m["code"] != "shutting_down":
                    return 1
            if m["type"] == "pose":
                poses += 1
                if args.count and poses >= args.count:
                    return 0
    except EOFError:
        return 0 if poses else 1
    except socket.timeout:
        print("no data from %s:%d for %.0f s" % (args.host, args.port, args.timeout), file=sys.stderr)
        return 1
    except (ProtocolError, ValueError, struct.error) as e:
        print("bad data from the server: %s" % e, file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        return 0
    finally:
        sock.close()


if __name__ == "__main__":
    sys.exit(main())
