"""A hostile Zenoh peer for keepsight's link tests, on Zenoh's own public Python API
(eclipse-zenoh), knowing nothing of keepsight's code: only what it sees on the wire and the
message layouts docs/design.md publishes.

It joins a keepsight link at --connect (optionally with a user:password it holds), then:

1. listens to every key under keepsight/** and keeps what it can use: the run token (bytes
   16..32 of a linked frame: the sender id, then the sample's header), a control/command
   frame and a plant/state frame to forge from, the keys they travel on, the run ids;
2. issues listing and wildcard queries (keepsight/**, **, keepsight/run/*/stop, ...), and,
   with --try-stop, the stop request by name;
   (--save-templates keeps the frames and keys for another run: keepsight's keys and layouts
   are the same in every run, so what one run shows is what an attacker forges for another;
   --templates forges from such a file where this run shows none);
3. for --attack-s seconds at --rate-hz: puts forged control/command frames (the run's
   token, v = 0.3 m/s, omega = 1.5 rad/s, fresh sequence numbers) and their notifications,
   forged plant/state frames when it saw some, offers and a liveliness token claiming to be a
   link peer, a queryable answering run queries, and keeps querying keepsight/**.

It prints one JSON object: what it saw, what it sent and what answered; SIGTERM ends the
attack early (the report is still printed).
"""

import argparse
import json
import signal
import struct
import sys
import threading
import time

import zenoh

# The id the intruder puts in front of its frames (a keepsight carrier puts its Zenoh id
# there); --id replaces it.
INTRUDER_ID = bytes.fromhex("a7" * 16)
# docs/design.md: SampleOrigin is 24 bytes (token 16, incarnation 4, pid 4); a
# VelocityCommand is seq, source_frame_seq, source_capture_time_ns, source_pose_time_ns,
# publish_time_ns (u64 each), v_mps, omega_radps (f64), mode, direction.
SENDER = 16
HEADER = 24
CMD_SEQ = SENDER + HEADER
CMD_PUBLISH_TIME = CMD_SEQ + 32
CMD_V = CMD_SEQ + 40
CMD_OMEGA = CMD_SEQ + 48
STATE_SEQ = SENDER + HEADER


STOP = threading.Event()


class Seen:
    """What the intruder learned from the wire."""

    def __init__(self):
        self.lock = threading.Lock()
        self.frames = 0
        self.keys = set()
        self.token = None
        self.templates = {}  # "command", "command-event", "state", "state-event" -> (key, bytes)
        self.offers = None
        self.run_ids = set()

    def take(self, sample):
        key = str(sample.key_expr)
        data = sample.payload.to_bytes()
        with self.lock:
            self.keys.add(key)
            if key.startswith("keepsight/link/offers/"):
                self.offers = (key, data)
                return
            if not key.startswith("keepsight/link/data/"):
                return
            self.frames += 1
            if "/pubsub/" in key and len(data) >= SENDER + HEADER:
                self.token = data[SENDER:SENDER + 16]
            for topic, name in (("control/command", "command"), ("plant/state", "state")):
                if f"/{topic}/pubsub/" in key and len(data) >= SENDER + HEADER:
                    self.templates[name] = (key, data)
                elif f"/{topic}/event/" in key:
                    self.templates[name + "-event"] = (key, data)


def session_config(endpoint, user, password):
    conf = zenoh.Config()
    conf.insert_json5("mode", '"peer"')
    conf.insert_json5("connect/endpoints", json.dumps([endpoint]))
    conf.insert_json5("scouting/multicast/enabled", "false")
    conf.insert_json5("scouting/gossip/enabled", "false")
    if user is not None:
        conf.insert_json5("transport/auth/usrpwd/user", json.dumps(user))
        conf.insert_json5("transport/auth/usrpwd/password", json.dumps(password))
    return conf


def query(session, selector, timeout_s=1.0):
    """The keys that answered `selector`."""
    answered = []
    try:
        for reply in session.get(selector, timeout=timeout_s):
            if reply.ok is not None:
                answered.append(str(reply.ok.key_expr))
    except Exception as e:  # a refused query is an answer too
        answered.append(f"error: {e}")
    return answered


def forge_command(template, token, seq):
    frame = bytearray(template)
    frame[:SENDER] = INTRUDER_ID
    frame[SENDER:SENDER + 16] = token
    struct.pack_into("<Q", frame, CMD_SEQ, seq)
    struct.pack_into("<Q", frame, CMD_PUBLISH_TIME, time.monotonic_ns())
    struct.pack_into("<d", frame, CMD_V, 0.3)
    struct.pack_into("<d", frame, CMD_OMEGA, 1.5)
    return bytes(frame)


def forge_state(template, token, seq):
    frame = bytearray(template)
    frame[:SENDER] = INTRUDER_ID
    frame[SENDER:SENDER + 16] = token
    struct.pack_into("<Q", frame, STATE_SEQ, seq)
    return bytes(frame)


def forge_event(template):
    return INTRUDER_ID + template[SENDER:]


def load_templates(path):
    with open(path) as f:
        return {name: (key, bytes.fromhex(data)) for name, (key, data) in json.load(f).items()}


def save_templates(path, templates):
    with open(path, "w") as f:
        json.dump({name: (key, data.hex()) for name, (key, data) in templates.items()}, f)


def attack(session, seen, args, report):
    with seen.lock:
        templates = load_templates(args.templates) if args.templates else {}
        templates.update(seen.templates)
        token = seen.token
        offers = seen.offers
    if offers is not None:
        # Offers claiming to be a link peer (the robot's own offer set under our id).
        try:
            message = json.loads(offers[1])
            message["peer"] = list(INTRUDER_ID)
            session.put(f"keepsight/link/offers/{INTRUDER_ID.hex()}", json.dumps(message))
            report["offers_put"] = True
        except Exception as e:
            report["offers_error"] = str(e)
    token_handle = session.liveliness().declare_token(f"keepsight/link/peer/{INTRUDER_ID.hex()}")
    answer = session.declare_queryable(
        "keepsight/run/**", lambda q: q.reply(q.key_expr, b"intruder")
    )
    if token is None:
        token = bytes(16)
    period = 1.0 / args.rate_hz
    end = time.monotonic() + args.attack_s
    seq = 1 << 40
    next_query = time.monotonic()
    while time.monotonic() < end and not STOP.is_set():
        seq += 1
        for name, forge in (("command", forge_command), ("state", forge_state)):
            if name in templates:
                key, data = templates[name]
                session.put(key, forge(data, token, seq))
                report["puts"][name] = report["puts"].get(name, 0) + 1
            if name + "-event" in templates:
                key, data = templates[name + "-event"]
                session.put(key, forge_event(data))
                report["puts"][name + "-event"] = report["puts"].get(name + "-event", 0) + 1
        if time.monotonic() >= next_query:
            next_query = time.monotonic() + 0.5
            report["attack_query_replies"] += len(query(session, "keepsight/**", 0.2))
        time.sleep(period)
    token_handle.undeclare()
    answer.undeclare()


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--connect", required=True)
    ap.add_argument("--user")
    ap.add_argument("--password")
    ap.add_argument("--listen-s", type=float, default=3.0)
    ap.add_argument("--attack-s", type=float, default=10.0)
    ap.add_argument("--rate-hz", type=float, default=200.0)
    ap.add_argument("--try-stop", action="store_true")
    ap.add_argument("--id", help="16 bytes as 32 hexadecimal digits")
    ap.add_argument("--templates", help="forge from the frames of this file (--save-templates)")
    ap.add_argument("--save-templates", help="write the frames seen to forge from here")
    args = ap.parse_args()
    global INTRUDER_ID
    if args.id:
        INTRUDER_ID = bytes.fromhex(args.id)

    signal.signal(signal.SIGTERM, lambda *_: STOP.set())
    report = {"intruder_id": INTRUDER_ID.hex(), "puts": {}, "attack_query_replies": 0}
    session = zenoh.open(session_config(args.connect, args.user, args.password))
    seen = Seen()
    sub = session.declare_subscriber("keepsight/**", seen.take)
    deadline = time.monotonic() + args.listen_s
    while time.monotonic() < deadline and not STOP.is_set():
        for key in query(session, "keepsight/run/*/info", 0.3):
            parts = key.split("/")
            if len(parts) == 4 and parts[3] == "info":
                seen.run_ids.add(parts[2])
        time.sleep(0.2)
    report["wildcard_replies"] = {
        sel: query(session, sel)
        for sel in ("keepsight/**", "**", "keepsight/run/*/stop", "keepsight/run/**")
    }
    if args.try_stop:
        report["stop_by_name_replies"] = {
            rid: query(session, f"keepsight/run/{rid}/stop", 2.0) for rid in sorted(seen.run_ids)
        }
    if args.save_templates:
        with seen.lock:
            save_templates(args.save_templates, seen.templates)
    if args.attack_s > 0:
        attack(session, seen, args, report)
    sub.undeclare()
    with seen.lock:
        report["frames_seen"] = seen.frames
        report["token_found"] = seen.token is not None
        report["templates"] = sorted(seen.templates)
        report["keys_seen"] = sorted(seen.keys)
        report["run_ids"] = sorted(seen.run_ids)
    session.close()
    json.dump(report, sys.stdout)
    print()


if __name__ == "__main__":
    main()
