"""Many annotators on one dataset at once: the real server on loopback, clients saving picks concurrently.

    .venv/bin/python benchmarks/bench_annotator_load.py [--clients 8 --saves 25 --racing-pairs 2 --rounds 10]

Each of ``--clients`` clients owns one episode and saves ``--saves`` picks on it, each with the version its own
last reply returned; ``--racing-pairs`` pairs of clients share one episode and, round by round (a barrier),
both save from the same version. Prints saves/s, p50/p99 latency, refusals by cause and lost writes (each
owner's last accepted values against the file; each race's last winner against the file), and exits 1 on any
lost write, any refused save on an episode nobody else touched, or a race round without exactly one winner.
Loopback only, bounded by the counts.
"""

from __future__ import annotations

import argparse
import http.client
import json
import statistics
import sys
import tempfile
import threading
import time
from pathlib import Path

from bench_annotator import SCHEMA, write

from conceptact.annotator.app import bind, make_server
from conceptact.annotator.store import AnnotationStore
from conceptact.data.concepts_io import ConceptAnnotations


class Client:
    """One annotator: a keep-alive HTTP connection and what it saved."""

    def __init__(self, port: int):
        self.conn = http.client.HTTPConnection("127.0.0.1", port, timeout=60)
        self.latencies: list[float] = []
        self.refused: list[str] = []
        self.accepted: dict[int, dict] = {}  # episode → values of the last accepted save

    def call(self, method: str, url: str, body: dict | None = None) -> tuple[int, dict]:
        data = None if body is None else json.dumps(body).encode()
        self.conn.request(method, url, body=data, headers={"Content-Type": "application/json"} if data else {})
        reply = self.conn.getresponse()
        return reply.status, json.loads(reply.read())

    def version(self, ep: int) -> str:
        status, body = self.call("GET", f"/api/episodes/{ep}")
        assert status == 200, body
        return body["version"]

    def save(self, ep: int, values: dict, version: str) -> tuple[int, dict]:
        t = time.perf_counter()
        status, body = self.call("PUT", f"/api/episodes/{ep}", {"values": values, "version": version})
        self.latencies.append(time.perf_counter() - t)
        if status == 200:
            self.accepted[ep] = body["episode"]["values"]
        else:
            self.refused.append(body.get("error", str(status)))
        return status, body


def pick(i: int) -> dict:
    cls = SCHEMA.classes[i % len(SCHEMA.classes)]
    return {cls.name: cls.values[(i // len(SCHEMA.classes)) % len(cls.values)]}


def own_episode(client: Client, ep: int, saves: int) -> None:
    version = client.version(ep)
    for i in range(saves):
        status, body = client.save(ep, pick(i), version)
        if status == 200:
            version = body["version"]


COLORS = SCHEMA["color"].values  # 4: a round's two values always differ from the one before (a real change)


def race(pair: list[Client], ep: int, rounds: int, winners: list[int]) -> None:
    """Both clients save one episode from the same version each round; record who won."""
    barrier = threading.Barrier(2)
    results: list[list[int]] = [[], []]
    status, _ = pair[0].save(ep, {"color": None}, pair[0].version(ep))  # no colour yet: round 0 changes it
    assert status == 200

    def run(k: int) -> None:
        for r in range(rounds):
            version = pair[k].version(ep)
            barrier.wait()
            status, _ = pair[k].save(ep, {"color": COLORS[(2 * r + k) % len(COLORS)]}, version)
            results[k].append(status)
            barrier.wait()  # both answered before the next round reads

    threads = [threading.Thread(target=run, args=(k,)) for k in (0, 1)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    for a, b in zip(*results):
        winners.append(0 if (a, b) == (200, 409) else 1 if (a, b) == (409, 200) else -1)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--clients", type=int, default=8)
    p.add_argument("--saves", type=int, default=25)
    p.add_argument("--racing-pairs", type=int, default=2)
    p.add_argument("--rounds", type=int, default=10)
    args = p.parse_args(argv)
    episodes = args.clients + args.racing_pairs
    root = write(Path(tempfile.mkdtemp()) / "ds", episodes)
    store = AnnotationStore.open(root, None)
    sock = bind("127.0.0.1", 0)
    server = make_server(store)
    threading.Thread(target=server.run, kwargs={"sockets": [sock]}, daemon=True).start()
    while not server.started:
        time.sleep(0.02)
    port = sock.getsockname()[1]

    owners = [Client(port) for _ in range(args.clients)]
    pairs = [[Client(port), Client(port)] for _ in range(args.racing_pairs)]
    winners: list[list[int]] = [[] for _ in pairs]
    threads = [threading.Thread(target=own_episode, args=(c, ep, args.saves)) for ep, c in enumerate(owners)]
    threads += [
        threading.Thread(target=race, args=(pair, args.clients + k, args.rounds, winners[k]))
        for k, pair in enumerate(pairs)
    ]
    tic = time.perf_counter()
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    wall = time.perf_counter() - tic
    server.should_exit = True

    on_disk = ConceptAnnotations.load(root, num_episodes=episodes)
    everyone = owners + [c for pair in pairs for c in pair]
    latencies = sorted(x for c in everyone for x in c.latencies)
    accepted = sum(len(c.latencies) - len(c.refused) for c in everyone)
    wrongly_refused = [e for c in owners for e in c.refused]
    race_refusals = sum(len(c.refused) for pair in pairs for c in pair)
    lost = [ep for ep, c in enumerate(owners) if on_disk.get(ep) != c.accepted.get(ep)]
    for k, pair in enumerate(pairs):
        ep, last = args.clients + k, winners[k][-1] if winners[k] else -1
        if last < 0 or on_disk.get(ep) != pair[last].accepted.get(ep):
            lost.append(ep)
    bad_rounds = sum(w < 0 for ws in winners for w in ws)

    who = f"{args.clients} on their own episodes, {args.racing_pairs} racing pairs"
    print(f"{len(everyone)} clients ({who}), {wall:.2f} s")
    print(f"saves accepted {accepted}, {accepted / wall:.0f} saves/s")
    p50, p99 = statistics.median(latencies), latencies[int(0.99 * (len(latencies) - 1))]
    print(f"latency p50 {p50 * 1e3:.1f} ms, p99 {p99 * 1e3:.1f} ms")
    print(f"refusals: racing on one episode {race_refusals} (expected {args.racing_pairs * args.rounds}), "
          f"on an episode nobody else touched {len(wrongly_refused)}")  # fmt: skip
    print(f"race rounds without exactly one winner {bad_rounds}; lost writes {len(lost)} {lost or ''}")
    failed = wrongly_refused or lost or bad_rounds or race_refusals != args.racing_pairs * args.rounds
    if wrongly_refused:
        print(f"first wrong refusal: {wrongly_refused[0]}", file=sys.stderr)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
