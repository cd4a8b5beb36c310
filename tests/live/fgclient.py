"""A small client of the Foxglove WebSocket protocol (subprotocol ``foxglove.sdk.v1``, as the
app speaks it to the SDK's server), for the bridge's tests: JSON ops and the binary frames
(message data 0x01, time 0x02, service call response 0x03), with waits on conditions."""
from __future__ import annotations

import itertools
import json
import struct
import time

from websockets.sync.client import connect

SUBPROTOCOL = "foxglove.sdk.v1"


class FoxgloveClient:
    def __init__(self, port: int, host: str = "127.0.0.1"):
        # close_timeout: a close with many unread frames (reading paused) or a dead bridge
        # waits this long for the closing handshake (websockets' default: 10 s)
        self.ws = connect(f"ws://{host}:{port}", subprotocols=[SUBPROTOCOL],
                          max_size=None, open_timeout=10, close_timeout=3).__enter__()
        self.server_info = None
        self.channels = {}          # topic -> advertised channel (dict)
        self.services = {}          # name -> advertised service (dict)
        self.statuses = []          # status messages (dict)
        self.param_replies = {}     # request id -> [parameters]
        self.param_updates = []     # parameterValues without id
        self.data = {}              # subscription id -> [(log_time, payload)]
        self.times = []             # Time frames (ns)
        self.service_replies = {}   # call id -> (encoding, payload)
        self.service_failures = {}  # call id -> message
        self._ids = itertools.count(1)
        self._sub_topic = {}

    # ---------------------------------------------------------------- reading
    def _handle(self, m):
        if isinstance(m, str):
            msg = json.loads(m)
            op = msg.get("op")
            if op == "serverInfo":
                self.server_info = msg
            elif op == "advertise":
                for ch in msg["channels"]:
                    self.channels[ch["topic"]] = ch
            elif op == "unadvertise":
                gone = set(msg["channelIds"])
                self.channels = {t: c for t, c in self.channels.items() if c["id"] not in gone}
            elif op == "advertiseServices":
                for s in msg["services"]:
                    self.services[s["name"]] = s
            elif op == "status":
                self.statuses.append(msg)
            elif op == "parameterValues":
                if msg.get("id") is not None:
                    self.param_replies[msg["id"]] = msg["parameters"]
                else:
                    self.param_updates.append(msg["parameters"])
            elif op == "serviceCallFailure":
                self.service_failures[msg["callId"]] = msg["message"]
            return
        op = m[0]
        if op == 0x01:
            sub, t = struct.unpack_from("<IQ", m, 1)
            self.data.setdefault(sub, []).append((t, bytes(m[13:])))
        elif op == 0x02:
            self.times.append(struct.unpack_from("<Q", m, 1)[0])
        elif op == 0x03:
            _sid, call, n = struct.unpack_from("<III", m, 1)
            enc = m[13:13 + n].decode()
            self.service_replies[call] = (enc, bytes(m[13 + n:]))

    def pump(self, timeout_s: float = 0.05) -> bool:
        try:
            m = self.ws.recv(timeout=timeout_s)
        except TimeoutError:
            return False
        self._handle(m)
        return True

    def wait(self, cond, timeout_s: float, what: str = "condition"):
        """Read until ``cond()`` is true; AssertionError naming ``what`` after the deadline."""
        end = time.monotonic() + timeout_s
        while True:
            v = cond()
            if v:
                return v
            if time.monotonic() > end:
                raise AssertionError(f"timed out after {timeout_s:g} s waiting for {what}")
            self.pump(0.05)

    # ---------------------------------------------------------------- requests
    def send(self, **msg):
        self.ws.send(json.dumps(msg))

    def subscribe(self, topic: str) -> int:
        sid = next(self._ids)
        self.send(op="subscribe", subscriptions=[{"id": sid,
                                                  "channelId": self.channels[topic]["id"]}])
        self._sub_topic[sid] = topic
        self.data.setdefault(sid, [])
        return sid

    def get_parameters(self, names, timeout_s=10.0, raw=False):
        """{name: value} of the reply (``raw``: the reply's parameters as sent, with their
        ``type`` hints)."""
        rid = f"get{next(self._ids)}"
        self.send(op="getParameters", parameterNames=list(names), id=rid)
        self.wait(lambda: rid in self.param_replies, timeout_s, f"parameterValues {rid}")
        if raw:
            return {p["name"]: p for p in self.param_replies[rid]}
        return {p["name"]: p.get("value") for p in self.param_replies[rid]}

    def set_parameters(self, params: dict, timeout_s=10.0):
        rid = f"set{next(self._ids)}"
        self.send(op="setParameters", id=rid,
                  parameters=[{"name": k, "value": v} for k, v in params.items()])
        self.wait(lambda: rid in self.param_replies, timeout_s, f"parameterValues {rid}")
        return {p["name"]: p.get("value") for p in self.param_replies[rid]}

    def call_service(self, name: str, payload: bytes, timeout_s=10.0):
        call = next(self._ids)
        head = struct.pack("<BIII", 0x02, self.services[name]["id"], call, 3) + b"cdr"
        self.ws.send(head + payload)
        self.wait(lambda: call in self.service_replies or call in self.service_failures,
                  timeout_s, f"service {name}")
        if call in self.service_failures:
            raise RuntimeError(self.service_failures[call])
        return self.service_replies[call]

    def close(self):
        self.ws.__exit__(None, None, None)
