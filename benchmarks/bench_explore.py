"""Load test of ``squidflow explore`` on loopback: concurrent sessions moving sliders.

    python benchmarks/bench_explore.py [--sessions 20] [--seconds 60] [--pause 1.0] [--set KEY=VALUE ...]

Starts the server (subprocess, a free port on 127.0.0.1, preset ``paper`` unless
``--set`` overrides keys), opens ``--sessions`` Bokeh sessions with
``bokeh.client`` (each a real websocket session of the app, as a browser tab
is), and in every session, until ``--seconds`` have passed: sets a random one
of U_B, ω, U_C, Y0 to a random value of its slider range, waits for the page's
metrics to show the run for that value, and pauses 0 to 2 × ``--pause`` s.
Every 10th move is a crafted bad value (NaN or out of range) that must come
back as a message on the page, with the server still serving.  The server's
resident memory (VmRSS) is sampled every second, then again after the sessions
close and the server has dropped them.

Errors counted: a move whose result does not arrive within 30 s, a session that
fails, an error message after a good value, no message after a bad one.
Prints one summary and writes it as JSON (``--out``, default
``results/bench_explore.json``).  Numbers measured here are in docs/explore.md.
"""

from __future__ import annotations

import argparse
import html
import json
import random
import re
import socket
import statistics
import subprocess
import sys
import threading
import time
from pathlib import Path

PARAMS = ("U_B", "omega", "U_C", "Y0")


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def rss_mb(pid: int) -> float:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024.0
    return float("nan")


def cpu_s(pid: int) -> float:
    """User + system CPU seconds of a process (/proc/PID/stat)."""
    import os

    f = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(f[11]) + int(f[12])) / os.sysconf("SC_CLK_TCK")


def start_server(overrides: list[str]) -> tuple[subprocess.Popen, int, list[str]]:
    port = free_port()
    args = [sys.executable, "-m", "squidflow.cli", "explore", "--port", str(port)]
    for o in overrides:
        args += ["--set", o]
    proc = subprocess.Popen(args, stderr=subprocess.PIPE, text=True)
    lines: list[str] = []
    ready = threading.Event()

    def read():
        for line in proc.stderr:
            lines.append(line)
            if "ready in" in line:
                ready.set()

    threading.Thread(target=read, daemon=True).start()
    if not ready.wait(900):
        proc.kill()
        raise SystemExit("server did not start:\n" + "".join(lines))
    return proc, port, lines


def shown_params(text: str) -> dict | None:
    m = re.search(r'data-params="([^"]*)"', text or "")
    return json.loads(html.unescape(m.group(1))) if m else None


def run_until(session, pred, timeout: float) -> bool:
    """Process the session's websocket messages until ``pred()`` or ``timeout`` s."""
    conn = session._connection  # bokeh.client runs its loop only while asked to
    loop = conn._loop
    handle = loop.call_later(timeout, loop.stop)
    try:
        conn._loop_until(pred)
    finally:
        loop.remove_timeout(handle)
    return bool(pred())


def session_worker(url: str, deadline: float, pause: float, seed: int, out: dict, lock: threading.Lock) -> None:
    from bokeh.client import pull_session

    rng = random.Random(seed)
    rec = {"latencies": [], "errors": [], "moves": 0, "bad_moves": 0}
    try:
        session = pull_session(url=url)
    except Exception as exc:  # noqa: BLE001 - counted and reported
        rec["errors"].append(f"connect: {exc!r}")
        with lock:
            out[seed] = rec
        return
    doc = session.document
    sliders = {p: doc.select_one({"name": p}) for p in PARAMS}
    metrics, message = doc.select_one({"name": "metrics"}), doc.select_one({"name": "message"})
    k = 0
    while time.time() < deadline:
        k += 1
        name = rng.choice(PARAMS)
        s = sliders[name]
        if k % 10 == 0:  # a crafted bad value: must be refused with a message
            bad = float("nan") if rng.random() < 0.5 else s.end * 10 + 1
            message.text = ""  # cleared locally: wait for the server's message
            s.value = bad
            ok = run_until(session, lambda: 'class="sf-err"' in (message.text or ""), 30)
            rec["bad_moves"] += 1
            if not ok or name not in message.text:
                rec["errors"].append(f"no message for {name} = {bad!r}")
        else:
            steps = round((s.end - s.start) / s.step)
            value = round(s.start + rng.randint(0, steps) * s.step, 10)
            if value == s.value:
                continue
            t0 = time.perf_counter()
            s.value = value
            ok = run_until(session, lambda: (p := shown_params(metrics.text)) is not None and p[name] == value, 30)
            dt = time.perf_counter() - t0
            rec["moves"] += 1
            if not ok:
                rec["errors"].append(f"no result within 30 s for {name} = {value}")
                break
            rec["latencies"].append(dt)
            if 'class="sf-err"' in (message.text or ""):
                rec["errors"].append(f"error message after a good value {name} = {value}: {message.text[:200]}")
        time.sleep(rng.uniform(0, 2 * pause))
    try:
        session.close()
    except Exception:  # noqa: BLE001
        pass
    with lock:
        out[seed] = rec


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--sessions", type=int, default=20)
    ap.add_argument("--seconds", type=float, default=60.0)
    ap.add_argument("--pause", type=float, default=1.0, help="mean pause between moves of one session, s")
    ap.add_argument("--set", action="append", default=[], dest="overrides", metavar="KEY=VALUE")
    ap.add_argument("--rounds", type=int, default=2, help="load rounds on the same server, each followed by the "
                    "settle wait (memory bounded: the second round ends where the first did)")
    ap.add_argument("--settle", type=float, default=40.0, help="s to wait after the sessions close before the "
                    "last memory sample (the server drops unused sessions after ~15-30 s)")
    ap.add_argument("--out", default="results/bench_explore.json")
    args = ap.parse_args(argv)

    proc, port, log = start_server(args.overrides)
    url = f"http://127.0.0.1:{port}/"
    try:
        samples: list[tuple[float, float]] = []
        stop = threading.Event()
        t_start = time.time()

        def sample():
            while not stop.is_set():
                samples.append((time.time() - t_start, rss_mb(proc.pid)))
                stop.wait(1.0)

        rss_idle = rss_mb(proc.pid)
        cpu0, client0 = cpu_s(proc.pid), time.process_time()
        threading.Thread(target=sample, daemon=True).start()
        out: dict = {}
        lock = threading.Lock()
        rounds = []
        for rnd in range(args.rounds):
            t_round = time.time() - t_start
            deadline = time.time() + args.seconds
            threads = [threading.Thread(target=session_worker,
                                        args=(url, deadline, args.pause, rnd * 1000 + i, out, lock))
                       for i in range(args.sessions)]
            for t in threads:
                t.start()
            for t in threads:
                t.join(args.seconds + 120)
            t_end = time.time() - t_start
            during = [r for t, r in samples if t_round <= t <= t_end]
            time.sleep(args.settle)
            rounds.append({"rss_max_mb": max(during) if during else None, "rss_after_settle_mb": rss_mb(proc.pid),
                           "rss_mean_last_10s_mb": statistics.fmean([r for t, r in samples if t_end - 10 <= t <= t_end]
                                                                   or [float("nan")])})
        t_load = time.time() - t_start
        server_cpu, client_cpu = cpu_s(proc.pid) - cpu0, time.process_time() - client0
        rss_during = [r for _, r in samples]
        stop.set()
        rss_after = rss_mb(proc.pid)
        alive = proc.poll() is None
        # the server still serves after the load
        import urllib.request

        status = urllib.request.urlopen(url, timeout=30).status
    finally:
        proc.terminate()
        proc.wait(20)

    lat = sorted(x for r in out.values() for x in r["latencies"])
    errors = [e for r in out.values() for e in r["errors"]]
    first = [r for t, r in samples if t <= 10]
    last = [r for t, r in samples if args.seconds - 10 <= t <= args.seconds]
    summary = {
        "sessions": args.sessions, "seconds": args.seconds, "pause_s": args.pause, "overrides": args.overrides,
        "sessions_reporting": len(out), "moves": sum(r["moves"] for r in out.values()),
        "bad_moves": sum(r["bad_moves"] for r in out.values()), "errors": len(errors), "error_examples": errors[:5],
        "latency_s": {"p50": statistics.median(lat) if lat else None,
                      "p95": lat[int(0.95 * (len(lat) - 1))] if lat else None, "max": lat[-1] if lat else None},
        "rss_mb": {"idle_before": rss_idle, "max_during": max(rss_during) if rss_during else None,
                   "mean_first_10s": statistics.fmean(first) if first else None,
                   "mean_last_10s_round1": statistics.fmean(last) if last else None, "after_settle": rss_after,
                   "rounds": rounds},
        "wall_s": t_load, "server_cpu_s": server_cpu, "client_cpu_s": client_cpu,
        "load_average": Path("/proc/loadavg").read_text().split()[:3],
        "server_alive": alive, "http_status_after": status,
    }
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(summary, indent=1))
    r, lt = summary["rss_mb"], summary["latency_s"]
    maxes = ", ".join(f"{x['rss_max_mb']:.0f}" for x in rounds)
    afters = ", ".join(f"{x['rss_after_settle_mb']:.0f}" for x in rounds)
    print(f"{args.sessions} sessions x {args.seconds:g} s: {summary['moves']} moves + {summary['bad_moves']} crafted "
          f"bad values, {summary['errors']} errors; latency p50 {lt['p50']:.3f} s, p95 {lt['p95']:.3f} s, "
          f"max {lt['max']:.3f} s; server RSS idle {r['idle_before']:.0f} MB, max {r['max_during']:.0f} MB, "
          f"max per round {maxes} MB, after each round's close {afters} MB;"
          f" serving after: HTTP {status}; CPU s server {server_cpu:.0f}, client {client_cpu:.0f} over {t_load:.0f} s")
    return 0 if not errors and alive else 1



if __name__ == "__main__":
    sys.exit(main())
