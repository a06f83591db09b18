"""The daemon's network service under load, on loopback, with its simulated lab in real time.

Starts ``labbot serve --sim`` (a temporary record and token file; or uses the daemon
at ``--connect`` with ``--token-file``, and ``--pid`` for its memory) and measures:

* state queries: ``status`` answers per second and p50/p99 latency (request written
  to answer read) with 1 and with 16 concurrent clients, each with one request
  outstanding (closed loop); the clients run in ``--procs`` processes, each
  driving its connections with one selector loop, so the figures are the daemon's
  and not the client library's;
* event fan-out: 16 subscribers to ``pose``, the rate each receives (the daemon
  bounds it to ``[server] pose_rate``) and the spread of one event's arrival over
  the subscribers, alone and while the 16 query clients run;
* the robot meanwhile: UnparkCharger and ParkCharger (real motion) run while the 16
  clients query, their times against the robot alone, and the overruns of its
  scheduler (periodic calls skipped because its loop ran late), from ``stats``;
* memory: the daemon's resident set (VmRSS) before and after 10,000 malformed
  requests (parse errors, invalid requests, unknown methods, bad parameters, a
  few lines over 64 KiB, and wrong tokens on fresh connections), and after
  10,000 more (growth that repeats is a leak, growth once is warm-up).

Targets (issue 8): at least 5,000 queries/s and p99 under 5 ms with 16 clients,
memory growth under 5 MiB. The machine's other load disturbs the figures (two
cores, shared; the lead re-measures on a quiet machine).

    .venv/bin/python bench/server.py [--seconds 5] [--procs 1]
    .venv/bin/python bench/server.py --connect HOST:PORT --token-file F [--pid PID]

The last line is a JSON object.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import os
import queue
import re
import selectors
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

STATUS = b'{"jsonrpc":"2.0","id":1,"method":"status"}\n'


def pct(xs: list[float], q: float) -> float:
    """The q-quantile (0..1) by linear interpolation between order statistics."""
    s = sorted(xs)
    if not s:
        return float("nan")
    k = (len(s) - 1) * q
    lo = int(k)
    hi = min(lo + 1, len(s) - 1)
    return s[lo] + (s[hi] - s[lo]) * (k - lo)


def rss_kib(pid: int) -> int:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1])
    raise RuntimeError("no VmRSS")


# -- the daemon ------------------------------------------------------------------------------

class Daemon:
    """``labbot serve --sim`` in a temporary directory, up once it says where it listens."""

    def __init__(self, directory: Path) -> None:
        cfg = directory / "robot.toml"
        cfg.write_text('[store]\npath = "labbot.db"\n\n[server]\nport = 0\n'
                       'token_file = "tokens"\nmax_connections = 128\n', encoding="utf-8")
        self.log = open(directory / "daemon.log", "w", encoding="utf-8")  # noqa: SIM115
        env = {**os.environ, "XDG_STATE_HOME": str(directory / "state")}
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "labconsole", "serve", "--sim", "--config", str(cfg)],
            cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=self.log, text=True)
        lines: queue.Queue[str] = queue.Queue()
        assert self.proc.stdout is not None
        out = self.proc.stdout
        threading.Thread(target=lambda: [lines.put(x) for x in out], daemon=True).start()
        end = time.monotonic() + 120.0
        while True:
            line = lines.get(timeout=max(0.1, end - time.monotonic()))
            m = re.search(r"listening on (\S+):(\d+)", line)
            if m:
                self.host, self.port = m.group(1), int(m.group(2))
                break
        self.token_file = directory / "tokens"
        self.pid = self.proc.pid

    def stop(self) -> int:
        self.proc.send_signal(signal.SIGTERM)
        code = self.proc.wait(60)
        self.log.close()
        return code


def token_of(token_file: Path, name: str) -> str:
    for line in token_file.read_text().splitlines():
        parts = line.split("#", 1)[0].split()
        if len(parts) == 3 and parts[0] == name:
            return parts[2]
    raise SystemExit(f"{token_file}: no client {name}")


def connect(addr: tuple[str, int], name: str, token: str) -> socket.socket:
    s = socket.create_connection(addr, timeout=10)
    s.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
    hello = json.dumps({"jsonrpc": "2.0", "id": 0, "method": "hello",
                        "params": {"client": name, "token": token}}).encode() + b"\n"
    s.sendall(hello)
    buf = b""
    while b"\n" not in buf:
        buf += s.recv(65536)
    if b'"result"' not in buf.split(b"\n", 1)[0]:
        raise SystemExit(f"hello refused: {buf[:200]!r}")
    return s


# -- load generators (in their own processes) ------------------------------------------------

def query_worker(addr: tuple[str, int], token: str, n: int, seconds: float,
                 warmup: float) -> dict[str, Any]:
    """``n`` connections, each with one status request outstanding, for ``seconds``."""
    sel = selectors.DefaultSelector()
    conns = []
    for _ in range(n):
        s = connect(addr, "operator", token)
        s.setblocking(False)
        st = {"sock": s, "buf": b"", "t0": 0.0}
        conns.append(st)
        sel.register(s, selectors.EVENT_READ, st)
    lat: list[float] = []
    start = time.perf_counter()
    t_measure = start + warmup
    end = t_measure + seconds
    for st in conns:
        st["t0"] = time.perf_counter()
        st["sock"].sendall(STATUS)
    answered = 0
    while True:
        now = time.perf_counter()
        if now >= end:
            break
        for key, _ in sel.select(timeout=end - now):
            st = key.data
            data = st["sock"].recv(1 << 20)
            if not data:
                raise SystemExit("the daemon closed a query connection")
            st["buf"] += data
            while b"\n" in st["buf"]:
                _line, st["buf"] = st["buf"].split(b"\n", 1)
                t = time.perf_counter()
                if st["t0"] >= t_measure:
                    lat.append(t - st["t0"])
                    answered += 1
                st["t0"] = t
                st["sock"].sendall(STATUS)
    for st in conns:
        st["sock"].close()
    return {"latencies": lat, "answered": answered, "seconds": seconds}


def subscriber_worker(addr: tuple[str, int], token: str, n: int,
                      seconds: float) -> dict[str, Any]:
    """``n`` subscribers to pose; arrival times of each event at each of them."""
    sel = selectors.DefaultSelector()
    conns = []
    sub = b'{"jsonrpc":"2.0","id":1,"method":"subscribe","params":{"kinds":["pose"]}}\n'
    for k in range(n):
        s = connect(addr, "operator", token)
        s.sendall(sub)
        s.setblocking(False)
        st = {"k": k, "sock": s, "buf": b""}
        conns.append(st)
        sel.register(s, selectors.EVENT_READ, st)
    arrivals: dict[int, list[float]] = {}
    counts = [0] * n
    t_start = time.perf_counter() + 0.5
    end = t_start + seconds
    while (now := time.perf_counter()) < end:
        for key, _ in sel.select(timeout=end - now):
            st = key.data
            st["buf"] += st["sock"].recv(1 << 20)
            while b"\n" in st["buf"]:
                line, st["buf"] = st["buf"].split(b"\n", 1)
                t = time.perf_counter()
                if t < t_start or b'"method":"event"' not in line:
                    continue
                seq = json.loads(line)["params"]["event"]["seq"]
                arrivals.setdefault(seq, []).append(t)
                counts[st["k"]] += 1
    for st in conns:
        st["sock"].close()
    spread = [max(v) - min(v) for v in arrivals.values() if len(v) == n]
    return {"counts": counts, "seconds": seconds, "spread": spread,
            "events": len(arrivals), "complete": len(spread)}


class Rpc:
    """A plain blocking client for the bench's own calls (functions, stats)."""

    def __init__(self, addr: tuple[str, int], name: str, token: str) -> None:
        self.sock = connect(addr, name, token)
        self.buf = b""
        self.n = 0

    def __call__(self, method: str, params: dict[str, Any] | None = None) -> Any:
        self.n += 1
        msg: dict[str, Any] = {"jsonrpc": "2.0", "id": self.n, "method": method}
        if params:
            msg["params"] = params
        self.sock.sendall(json.dumps(msg).encode() + b"\n")
        while True:
            while b"\n" not in self.buf:
                self.buf += self.sock.recv(1 << 20)
            line, self.buf = self.buf.split(b"\n", 1)
            answer = json.loads(line)
            if answer.get("id") == self.n:
                if "error" in answer:
                    raise SystemExit(f"{method}: {answer['error']}")
                return answer["result"]

    def run(self, function: str) -> dict[str, Any]:
        """Run ``function`` to its end; its job."""
        job = self("call", {"function": function})
        while job["state"] in ("queued", "running"):
            time.sleep(0.1)
            job = self("job", {"job_id": job["id"]})
        return job

    def close(self) -> None:
        self.sock.close()


def _duration(job: dict[str, Any] | None) -> float | None:
    if job is None or job["state"] != "done" or job["started"] is None:
        return None
    return round(job["ended"] - job["started"], 3)


def _round_trip(rpc: Rpc) -> dict[str, Any]:
    """UnparkCharger, then ParkCharger (if the first was done): their times and outcomes."""
    t0 = time.monotonic()
    unpark = rpc.run("UnparkCharger")
    park = rpc.run("ParkCharger") if unpark["state"] == "done" else None
    jobs = [j for j in (unpark, park) if j is not None]
    return {"UnparkCharger_s": _duration(unpark), "ParkCharger_s": _duration(park),
            "states": [j["state"] for j in jobs],
            "errors": [j["error"] for j in jobs if j["error"]],
            "wall_s": round(time.monotonic() - t0, 3)}


def _run_queries(addr: tuple[str, int], token: str, clients: int, procs: int,
                 seconds: float, rpc: Rpc | None = None) -> dict[str, Any]:
    """The closed-loop query clients; with ``rpc``, the robot meanwhile runs UnparkCharger
    and ParkCharger, and the scheduler's overruns are counted."""
    procs = max(1, min(procs, clients))
    per = [clients // procs + (1 if i < clients % procs else 0) for i in range(procs)]
    ctx = mp.get_context("spawn")
    extra: dict[str, Any] = {}
    with ctx.Pool(procs) as pool:
        pending = pool.starmap_async(query_worker, [(addr, token, k, seconds, 0.5)
                                                    for k in per])
        if rpc is not None:
            before = rpc("stats")["robot"]["scheduler_overruns"]
            time.sleep(1.0)
            extra = {"functions_meanwhile": _round_trip(rpc)}
        results = pending.get(seconds + 120)
        if rpc is not None:
            extra["scheduler_overruns"] = rpc("stats")["robot"]["scheduler_overruns"] - before
    lat = [x for r in results for x in r["latencies"]]
    answered = sum(r["answered"] for r in results)
    return {"clients": clients, "processes": procs, "queries_per_s": answered / seconds,
            "p50_ms": pct(lat, 0.5) * 1e3, "p99_ms": pct(lat, 0.99) * 1e3,
            "max_ms": max(lat) * 1e3 if lat else float("nan"), "answers": answered, **extra}


def _fanout(addr: tuple[str, int], token: str, subscribers: int, seconds: float,
            with_queries: int, procs: int) -> dict[str, Any]:
    ctx = mp.get_context("spawn")
    with ctx.Pool(1 + (procs if with_queries else 0)) as pool:
        fan = pool.apply_async(subscriber_worker, (addr, token, subscribers, seconds))
        loads = []
        if with_queries:
            per = [with_queries // procs + (1 if i < with_queries % procs else 0)
                   for i in range(procs)]
            loads = [pool.apply_async(query_worker, (addr, token, k, seconds, 0.5))
                     for k in per]
        r = fan.get(seconds + 60)
        answered = sum(x.get(seconds + 60)["answered"] for x in loads)
    rates = [c / r["seconds"] for c in r["counts"]]
    return {"subscribers": subscribers, "rate_min_hz": min(rates), "rate_mean_hz":
            sum(rates) / len(rates), "rate_max_hz": max(rates),
            "events": r["events"], "received_by_all": r["complete"],
            "spread_p50_ms": pct(r["spread"], 0.5) * 1e3,
            "spread_p99_ms": pct(r["spread"], 0.99) * 1e3,
            "queries_per_s_meanwhile": answered / seconds if with_queries else None}


def _malformed(addr: tuple[str, int], token: str, n: int) -> int:
    """Send ``n`` malformed requests; count the error answers."""
    kinds = [b"{oops", b'{"jsonrpc":"2.0","id":1}', b'{"jsonrpc":"2.0","id":2,"method":"nope"}',
             b'{"jsonrpc":"2.0","id":3,"method":"call","params":{"fn":1}}', b"[]",
             b'{"jsonrpc":"1.0","id":4,"method":"status"}', b"[1,2,3]",
             b'{"jsonrpc":"2.0","id":5,"method":"job","params":[7]}']
    conns = [connect(addr, "operator", token) for _ in range(4)]
    answers = 0
    sent = 0
    big = b"x" * 70000
    wrong = json.dumps({"jsonrpc": "2.0", "id": 1, "method": "hello",
                        "params": {"client": "operator", "token": "w" * 43}}).encode() + b"\n"
    i = 0
    while sent < n:
        s = conns[i % len(conns)]
        batch = []
        for _ in range(50):
            k = sent % 200
            if k == 199:
                batch.append(big)          # one line over 64 KiB in 200
            else:
                batch.append(kinds[sent % len(kinds)])
            sent += 1
        s.sendall(b"\n".join(batch) + b"\n")
        buf = b""
        got = 0
        while got < len(batch):
            buf += s.recv(1 << 20)
            got = buf.count(b"\n")
        answers += got
        i += 1
        if i % 40 == 0:                    # a wrong token on a fresh connection
            w = socket.create_connection(addr, timeout=10)
            w.sendall(wrong)
            while w.recv(65536):
                pass
            w.close()
            answers += 1
            sent += 1
    for s in conns:
        s.close()
    return answers


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seconds", type=float, default=5.0, help="each measurement's length")
    ap.add_argument("--procs", type=int, default=1,
                    help="client processes for the 16 clients (on two cores, one: the clients, "
                    "the server's loop and the robot then need about two cores in all)")
    ap.add_argument("--connect", metavar="HOST:PORT", default=None)
    ap.add_argument("--token-file", type=Path, default=None)
    ap.add_argument("--pid", type=int, default=None, help="the daemon's pid (for its memory)")
    args = ap.parse_args()
    tmp = tempfile.TemporaryDirectory(prefix="labbot-bench-")
    daemon = None
    if args.connect:
        host, port = args.connect.rsplit(":", 1)
        addr = (host, int(port))
        if args.token_file is None:
            raise SystemExit("--connect needs --token-file")
        token_file, pid = args.token_file, args.pid
    else:
        t0 = time.perf_counter()
        daemon = Daemon(Path(tmp.name))
        print(f"daemon up in {time.perf_counter() - t0:.1f} s on {daemon.host}:{daemon.port} "
              f"(pid {daemon.pid})")
        addr, token_file, pid = (daemon.host, daemon.port), daemon.token_file, daemon.pid
    token = token_of(token_file, "operator")
    time.sleep(2.0)   # let the robot settle (localization, first scans)
    fig: dict[str, Any] = {"benchmark": "server", "seconds": args.seconds,
                           "cpus": os.cpu_count(), "load_avg_1min": os.getloadavg()[0]}
    rpc = Rpc(addr, "operator", token)
    # the robot alone: its functions' times and the scheduler's overruns without clients
    o0 = rpc("stats")["robot"]["scheduler_overruns"]
    t0 = time.monotonic()
    idle = _round_trip(rpc)
    idle["overruns_per_s"] = ((rpc("stats")["robot"]["scheduler_overruns"] - o0)
                              / (time.monotonic() - t0))
    print(f"robot alone: UnparkCharger {idle['UnparkCharger_s']} s, ParkCharger "
          f"{idle['ParkCharger_s']} s ({', '.join(idle['states'])}), scheduler overruns "
          f"{idle['overruns_per_s']:.1f} /s" + "".join(f"; {e}" for e in idle["errors"]))
    if idle["states"] != ["done", "done"]:
        # a failed function leaves attributes unknown: an operator's confirmation (the
        # robot is where the failed move stopped it; the bench only needs it callable)
        rpc("abort")
        rpc("confirm_state", {"values": {"holding": "charger"}})
    one = _run_queries(addr, token, 1, 1, args.seconds)
    print(f"status, 1 client:    {one['queries_per_s']:8.0f} /s   p50 {one['p50_ms']:6.3f} ms"
          f"   p99 {one['p99_ms']:6.3f} ms   max {one['max_ms']:6.2f} ms")
    many = _run_queries(addr, token, 16, args.procs, max(args.seconds, 8.0), rpc)
    print(f"status, 16 clients:  {many['queries_per_s']:8.0f} /s   p50 {many['p50_ms']:6.3f} ms"
          f"   p99 {many['p99_ms']:6.3f} ms   max {many['max_ms']:6.2f} ms   "
          f"({many['processes']} client processes)")
    fm = many["functions_meanwhile"]
    print(f"  meanwhile the robot: UnparkCharger {fm['UnparkCharger_s']} s, ParkCharger "
          f"{fm['ParkCharger_s']} s ({', '.join(fm['states'])}), scheduler overruns "
          f"{many['scheduler_overruns'] / max(args.seconds, 8.0):.1f} /s"
          + "".join(f"; {e}" for e in fm["errors"]))
    fan = _fanout(addr, token, 16, args.seconds, 0, args.procs)
    print(f"pose to 16 subscribers: {fan['rate_min_hz']:.1f} to {fan['rate_max_hz']:.1f} Hz "
          f"each, {fan['received_by_all']}/{fan['events']} events reached all 16; arrival "
          f"spread p50 {fan['spread_p50_ms']:.2f} ms, p99 {fan['spread_p99_ms']:.2f} ms")
    fan_load = _fanout(addr, token, 16, args.seconds, 16, args.procs)
    print(f"  while 16 clients query ({fan_load['queries_per_s_meanwhile']:.0f} /s): "
          f"{fan_load['rate_min_hz']:.1f} to {fan_load['rate_max_hz']:.1f} Hz each, "
          f"spread p99 {fan_load['spread_p99_ms']:.2f} ms")
    mem: dict[str, Any] = {}
    if pid is not None:
        before = rss_kib(pid)
        a1 = _malformed(addr, token, 10_000)
        time.sleep(1.0)
        after1 = rss_kib(pid)
        a2 = _malformed(addr, token, 10_000)
        time.sleep(1.0)
        after2 = rss_kib(pid)
        mem = {"rss_before_mib": before / 1024, "rss_after_10k_mib": after1 / 1024,
               "rss_after_20k_mib": after2 / 1024, "growth_10k_mib": (after1 - before) / 1024,
               "growth_next_10k_mib": (after2 - after1) / 1024, "error_answers": a1 + a2}
        print(f"memory: {mem['rss_before_mib']:.1f} MiB, after 10,000 malformed requests "
              f"{mem['rss_after_10k_mib']:.1f} MiB ({mem['growth_10k_mib']:+.2f}), after "
              f"10,000 more {mem['rss_after_20k_mib']:.1f} MiB "
              f"({mem['growth_next_10k_mib']:+.2f}); {a1 + a2} error answers")
    rpc.close()
    fig.update({"robot_alone": idle, "status_1": one, "status_16": many, "fanout": fan,
                "fanout_under_load": fan_load, "memory": mem})
    fig["targets"] = {
        "queries_per_s_16_ge_5000": many["queries_per_s"] >= 5000,
        "p99_16_lt_5ms": many["p99_ms"] < 5.0,
        "memory_growth_lt_5mib": (mem.get("growth_10k_mib", 0.0) < 5.0) if mem else None}
    if daemon is not None:
        fig["daemon_exit"] = daemon.stop()
    tmp.cleanup()
    print(json.dumps(fig))


if __name__ == "__main__":
    main()
