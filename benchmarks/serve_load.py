"""Load on ``progport serve``: ``--requests`` POST /act from ``--clients`` concurrent clients, beside one
decision in process through ``Policy.act`` (``policy_latency.py``'s timing, imported, on one thread).

Run: ``.venv/bin/python benchmarks/serve_load.py [--requests 500] [--clients 4] [--repeats 30]``.

The server is a real ``progport serve --port 0 --threads 1`` subprocess (default: learned grounding +
the shipped transporter, CPU, one torch thread), fed the first observation of a test episode as a
PNG and a float32 .npy, base64 in JSON (docs/real-robot.md, "Server"). After a warm-up request, it
times ``--repeats`` decisions in process and ``--repeats`` requests one at a time (the latency one
robot sees), alternating blocks of 5 so a shared machine's load weighs on both alike, then
``--requests`` from ``--clients`` threads at once (the server serialises calls into the policy: the
extra clients queue).
Every answer must be HTTP 200 with ``ok`` and the pick/place pixels of the in-process decision; any
other is counted as an error. Prints one JSON line: in-process p50/p90, sequential p50/p99 through
the server, concurrent p50/p99, requests/s, errors, the CPU count and the settings.
"""

from __future__ import annotations

import argparse
import base64
import io
import json
import os
import platform
import signal
import subprocess
import sys
import time
import urllib.error
import urllib.request
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np
from PIL import Image
from policy_latency import percentile, scene, time_decisions

ROOT = Path(__file__).resolve().parents[1]
BLOCK = 5


def body_of(obs: Any) -> bytes:
    """The /act JSON body of ``obs``: a PNG and a float32 .npy, base64."""
    png, npy = io.BytesIO(), io.BytesIO()
    Image.fromarray(obs.rgb).save(png, format="PNG")
    np.save(npy, obs.height.astype(np.float32))
    record = {
        "instruction": obs.instruction,
        "rgb": base64.b64encode(png.getvalue()).decode("ascii"),
        "height": base64.b64encode(npy.getvalue()).decode("ascii"),
        "min_confidence": 0.0,
    }
    return json.dumps(record).encode("utf-8")


def start_server(grounding: str, action: str) -> tuple[subprocess.Popen[str], str]:
    """``progport serve --port 0 --threads 1`` and its URL, once it is ready."""
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    process = subprocess.Popen(
        [sys.executable, "-m", "progport.cli", "serve", "--port", "0", "--threads", "1",
         "--grounding", grounding, "--action", action],
        stdout=subprocess.PIPE, text=True, cwd=ROOT, env=env,
    )  # fmt: skip
    assert process.stdout is not None
    line = process.stdout.readline()
    if not line.startswith("serving on "):
        process.kill()
        raise SystemExit(f"error: the server did not start ({line!r})")
    return process, line.split()[-1]


def post(url: str, body: bytes) -> tuple[float, int, Any]:
    """(milliseconds, HTTP status, JSON answer or the error text) of one POST /act."""
    req = urllib.request.Request(url + "/act", data=body, headers={"Content-Type": "application/json"})
    start = time.perf_counter()
    try:
        with urllib.request.urlopen(req, timeout=120) as answer:
            status, data = answer.status, answer.read()
    except urllib.error.HTTPError as err:
        status, data = err.code, err.read()
    except OSError as err:
        return (time.perf_counter() - start) * 1000.0, 0, str(err)
    elapsed = (time.perf_counter() - start) * 1000.0
    try:
        return elapsed, status, json.loads(data)
    except ValueError:
        return elapsed, status, data[:200].decode("utf-8", "replace")


def correct(status: int, answer: Any, expected: tuple[list[int], list[int]]) -> bool:
    return (
        status == 200 and isinstance(answer, dict) and answer.get("ok") is True
        and (answer["pose0"]["pixel"], answer["pose1"]["pixel"]) == expected
    )  # fmt: skip


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--requests", type=int, default=500, help="concurrent-phase requests")
    parser.add_argument("--clients", type=int, default=4, help="concurrent clients")
    parser.add_argument("--repeats", type=int, default=30, help="in-process and one-at-a-time requests")
    parser.add_argument("--task", default="put-blocks-in-bowls", help="benchmark task of the scene")
    parser.add_argument("--seed", type=int, default=10001, help="test episode seed of the scene")
    parser.add_argument("--grounding", default="learned")
    parser.add_argument("--action", default="transporter")
    args = parser.parse_args(argv)
    if min(args.requests, args.clients, args.repeats) < 1:
        parser.error("--requests, --clients and --repeats must be at least 1")
    os.environ.setdefault("OMP_NUM_THREADS", "1")

    import torch

    torch.set_num_threads(1)

    import progport

    obs = scene(args.task, args.seed)
    policy = progport.Policy.load(grounding=args.grounding, action=args.action)
    decision = policy.act(obs.rgb, obs.height, obs.instruction, min_confidence=0.0)
    expected = (list(decision.pick.pixel), list(decision.place.pixel))

    body = body_of(obs)
    process, url = start_server(args.grounding, args.action)
    try:
        post(url, body)  # warm-up (lazy weights)
        # in process and one at a time through the server in alternating blocks of BLOCK, so a shared
        # machine's changing load weighs on both alike (time_decisions adds one untimed call per block)
        in_process_ms: list[float] = []
        sequential: list[tuple[float, int, Any]] = []
        for start in range(0, args.repeats, BLOCK):
            count = min(BLOCK, args.repeats - start)
            in_process_ms += time_decisions(policy, obs, count)[1]
            sequential += [post(url, body) for _ in range(count)]
        start = time.perf_counter()
        with ThreadPoolExecutor(args.clients) as pool:
            concurrent = list(pool.map(lambda _: post(url, body), range(args.requests)))
        wall_s = time.perf_counter() - start
    finally:
        process.send_signal(signal.SIGTERM)
        code = process.wait(timeout=60)
    errors = [r for r in (*sequential, *concurrent) if not correct(r[1], r[2], expected)]
    seq_ms = [r[0] for r in sequential]
    conc_ms = [r[0] for r in concurrent]
    record = {
        "grounding": args.grounding,
        "action": args.action,
        "task": args.task,
        "seed": args.seed,
        "body_kib": round(len(body) / 1024, 1),
        "in_process_p50_ms": round(percentile(in_process_ms, 0.5), 1),
        "in_process_p90_ms": round(percentile(in_process_ms, 0.9), 1),
        "sequential_requests": args.repeats,
        "sequential_p50_ms": round(percentile(seq_ms, 0.5), 1),
        "sequential_p99_ms": round(percentile(seq_ms, 0.99), 1),
        "requests": args.requests,
        "clients": args.clients,
        "concurrent_p50_ms": round(percentile(conc_ms, 0.5), 1),
        "concurrent_p99_ms": round(percentile(conc_ms, 0.99), 1),
        "requests_per_s": round(args.requests / wall_s, 2),
        "errors": len(errors),
        "first_error": None if not errors else str(errors[0][1:])[:300],
        "server_exit": code,
        "threads": 1,
        "cpus": os.cpu_count(),
        "machine": platform.processor() or platform.machine(),
    }
    print(json.dumps(record))
    return 1 if errors or code != 0 else 0


if __name__ == "__main__":
    raise SystemExit(main())
