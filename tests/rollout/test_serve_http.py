"""``progport serve`` (issue 30 item 4): a real server process, a real HTTP client (urllib, http.client).

One server per module (learned grounding, the shipped model, + the heuristic action: no user weights,
a few seconds to load), ``--port 0`` (the port it prints), ``--max-body-mb 1``. ``/act`` answers what
``progport act`` prints for the same files; concurrent requests do not mix; bad input is 400 with one
line, an over-size body 413 before it is sent; bound to 127.0.0.1; SIGTERM exits 0. The last test stops
the module's server.
"""

from __future__ import annotations

import base64
import http.client
import io
import json
import os
import signal
import subprocess
import sys
import time
import urllib.error
import urllib.request
from collections.abc import Iterator
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from cli_checks import refused
from conftest import Runner
from heightmaps import heightmap_files
from PIL import Image

from progport.core.records import Observation

TASK, SEED = "put-blocks-in-bowls", 10001
OPTIONS = ("--grounding", "learned", "--action", "heuristic", "--min-confidence", "0")


@dataclass(frozen=True)
class Server:
    process: subprocess.Popen[str]
    url: str
    port: int


def _env(cache: Path) -> dict[str, str]:
    return {"PROGPORT_CACHE": str(cache), "PATH": "/usr/bin:/bin", "OMP_NUM_THREADS": "1"}


def start_server(cache: Path, *extra: str) -> Server:
    """``progport serve --port 0 ...`` in a subprocess, once it printed ``serving on URL``."""
    process = subprocess.Popen(
        [sys.executable, "-m", "progport.cli", "serve", "--port", "0", "--threads", "1", *OPTIONS, *extra],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=_env(cache),
    )  # fmt: skip
    assert process.stdout is not None
    line = process.stdout.readline()  # blocks until ready (or the process ends: an empty line)
    if not line.startswith("serving on http://"):
        process.kill()
        _, err = process.communicate(timeout=30)
        pytest.fail(f"the server did not start: {line!r} {err[-2000:]}")
    url = line.split()[-1]
    return Server(process, url, int(url.rsplit(":", 1)[1]))


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Server]:
    running = start_server(tmp_path_factory.mktemp("serve-cache"), "--max-body-mb", "1")
    yield running
    if running.process.poll() is None:
        running.process.kill()
        running.process.communicate(timeout=30)


@pytest.fixture(scope="module")
def scene(tmp_path_factory: pytest.TempPathFactory) -> tuple[Observation, Path, list[str]]:
    """A rendered test observation as the files ``progport act`` reads."""
    folder = tmp_path_factory.mktemp("scene")
    obs, _, files = heightmap_files(TASK, SEED, folder)
    return obs, folder, files


def b64(data: bytes) -> str:
    return base64.b64encode(data).decode("ascii")


def npy_bytes(array: np.ndarray) -> bytes:
    buffer = io.BytesIO()
    np.save(buffer, array)
    return buffer.getvalue()


def png_bytes(rgb: np.ndarray) -> bytes:
    buffer = io.BytesIO()
    Image.fromarray(rgb).save(buffer, format="PNG")
    return buffer.getvalue()


def act_body(folder: Path, instruction: str, **extra: Any) -> dict[str, Any]:
    """The /act body of the scene's files (the very bytes ``progport act`` reads)."""
    body = {
        "instruction": instruction,
        "rgb": b64((folder / "rgb.png").read_bytes()),
        "height": b64((folder / "depth.npy").read_bytes()),
    }
    return {**body, **extra}


def request(url: str, path: str, body: Any = None, timeout: float = 60) -> tuple[int, Any]:
    """(status, JSON answer) of GET (``body`` None) or POST ``body`` as JSON."""
    data = None if body is None else json.dumps(body).encode("utf-8")
    req = urllib.request.Request(url + path, data=data, headers={"Content-Type": "application/json"})
    try:
        with urllib.request.urlopen(req, timeout=timeout) as answer:
            return answer.status, json.loads(answer.read())
    except urllib.error.HTTPError as err:
        with err:
            return err.code, json.loads(err.read())


def one_line_error(status: int, answer: Any, code: int, needle: str) -> None:
    assert status == code, answer
    assert set(answer) == {"error"} and needle in answer["error"] and "\n" not in answer["error"], answer


def _close(a: Any, b: Any) -> bool:
    """Equal, floats to 1e-5 relative (another process may sum torch kernels in another order)."""
    if isinstance(a, float) or isinstance(b, float):
        return a == pytest.approx(b, rel=1e-5, abs=1e-6)
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(_close(a[k], b[k]) for k in a)
    if isinstance(a, list) and isinstance(b, list):
        return len(a) == len(b) and all(_close(x, y) for x, y in zip(a, b, strict=True))
    return bool(a == b)


def test_health_names_the_backends_and_the_server_listens_on_loopback_only(server: Server) -> None:
    status, answer = request(server.url, "/health")
    assert status == 200
    assert answer == {"ok": True, "grounding": "learned", "action": "heuristic", "version": answer["version"],
                      "min_confidence": 0.0}  # fmt: skip
    assert server.url.startswith("http://127.0.0.1:")
    # the kernel's own table of listening sockets: this port on 127.0.0.1 (0100007F), nowhere else
    listening = []
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        if os.path.exists(table):
            for row in Path(table).read_text().splitlines()[1:]:
                local, state = row.split()[1], row.split()[3]
                if state == "0A" and int(local.rsplit(":", 1)[1], 16) == server.port:
                    listening.append(local.rsplit(":", 1)[0])
    if os.path.exists("/proc/net/tcp"):
        assert listening == ["0100007F"], listening


def test_act_answers_what_progport_act_prints_for_the_same_files(
    server: Server, scene: tuple[Observation, Path, list[str]], progport: Runner, tmp_path: Path
) -> None:
    obs, folder, files = scene
    status, answer = request(server.url, "/act", act_body(folder, obs.instruction))
    assert status == 200, answer
    done = progport("act", obs.instruction, *files, *OPTIONS, cache=tmp_path)
    assert done.returncode == 0, done.stderr
    printed = json.loads(done.stdout)
    assert answer["ok"] is True and answer["pose0"]["pixel"] == printed["pose0"]["pixel"]
    assert answer["pose1"]["pixel"] == printed["pose1"]["pixel"]
    assert answer["program_text"] == printed["program_text"] and answer["primitive"] == printed["primitive"]
    assert _close(answer, printed)


def test_parse_answers_what_parse_json_prints(server: Server, progport: Runner, tmp_path: Path) -> None:
    text = "put the red block in the green bowl"
    status, answer = request(server.url, "/parse", {"instruction": text})
    assert status == 200
    done = progport("parse", "--json", text, cache=tmp_path)
    assert done.returncode == 0, done.stderr
    assert answer == json.loads(done.stdout) and answer["ok"] is True


def test_four_concurrent_acts_each_get_their_own_answer(
    server: Server, scene: tuple[Observation, Path, list[str]]
) -> None:
    """Requests with different instructions and scenes, 4 at a time: each answer is the one the same
    request gets alone (the policy is called under a lock; decoding runs in parallel)."""
    obs, folder, _ = scene
    flipped = folder / "flipped"
    flipped.mkdir(exist_ok=True)
    Image.fromarray(np.ascontiguousarray(obs.rgb[::-1])).save(flipped / "rgb.png")
    np.save(flipped / "depth.npy", np.ascontiguousarray(obs.height[::-1]))
    other = obs.instruction.replace(" block", " zorp block", 1)  # nothing matches: ok false
    bodies = [act_body(folder, obs.instruction), act_body(flipped, obs.instruction), act_body(folder, other)]
    alone = [request(server.url, "/act", body) for body in bodies]
    assert [a[1]["ok"] for a in alone] == [True, True, False]
    assert alone[0][1]["pose0"] != alone[1][1]["pose0"]  # the two scenes differ, so a mix-up shows
    jobs = [i % len(bodies) for i in range(8)]
    with ThreadPoolExecutor(4) as pool:
        answers = list(pool.map(lambda i: request(server.url, "/act", bodies[i]), jobs))
    for i, got in zip(jobs, answers, strict=True):
        assert got[0] == 200 and _close(got[1], alone[i][1]), (i, got)


def test_not_acting_is_200_with_ok_false_and_its_reason(
    server: Server, scene: tuple[Observation, Path, list[str]]
) -> None:
    obs, folder, _ = scene
    text = obs.instruction.replace(" block", " zorp block", 1)
    status, answer = request(server.url, "/act", act_body(folder, text))
    assert status == 200 and answer["ok"] is False and answer["reason"] == "nothing-matches"
    assert answer["word"] == "zorp"
    # a sentence without a reading: 200, ok false and the parser's error, as act prints it (exit 1)
    status, answer = request(server.url, "/act", act_body(folder, "blue"))
    assert status == 200 and answer["ok"] is False and "whole text parses only as" in answer["error"]["message"]
    assert set(answer) == {"instruction", "ok", "error"}
    # a request's own min_confidence overrides the server's 0: the learned masks peak below 1, so it abstains
    status, answer = request(server.url, "/act", act_body(folder, obs.instruction, min_confidence=1.0))
    assert status == 200 and answer["ok"] is False and answer["reason"] == "abstained", answer


@pytest.mark.parametrize(
    ("change", "needle"),
    [
        ({"rgb": b64(png_bytes(np.zeros((100, 100, 3), np.uint8)))}, "rgb: image is 100x100 pixels"),
        ({"rgb": "not base64!"}, "rgb: not base64"),
        ({"rgb": b64(b"not an image")}, "rgb: cannot read the RGB image"),
        ({"height": b64(npy_bytes(np.full((320, 160), np.nan)))}, "height: 51200 values are NaN"),
        ({"height": b64(npy_bytes(np.zeros((160, 320))))}, "height: shape (160, 320)"),
        ({"height": b64(npy_bytes(np.zeros((320, 160), bool)))}, "height: heights must be real numbers"),
        ({"height": b64(b"\x93NUMPY nonsense")}, "height: not a .npy array"),
        ({"instruction": "word " * 5000}, "instruction:"),
        ({"instruction": 7}, "instruction: Input should be a valid string"),
        ({"min_confidence": 2.0}, "min_confidence: expected a number in [0, 1]"),
        ({"extra": 1}, "extra: Extra inputs are not permitted"),
    ],
)
def test_bad_input_is_400_with_one_line(
    server: Server, scene: tuple[Observation, Path, list[str]], change: dict[str, Any], needle: str
) -> None:
    obs, folder, _ = scene
    status, answer = request(server.url, "/act", {**act_body(folder, obs.instruction), **change})
    one_line_error(status, answer, 400, needle)


def test_a_missing_field_or_bad_json_is_400(server: Server) -> None:
    one_line_error(*request(server.url, "/act", {"instruction": "put it"}), 400, "rgb: Field required")
    req = urllib.request.Request(server.url + "/parse", data=b"{not json", headers={"Content-Type": "application/json"})
    with pytest.raises(urllib.error.HTTPError) as err:
        urllib.request.urlopen(req, timeout=30)
    with err.value:
        one_line_error(err.value.code, json.loads(err.value.read()), 400, "not valid JSON")


def test_an_over_size_body_is_413_before_it_is_sent(server: Server) -> None:
    """A Content-Length over --max-body-mb (1 MiB) is refused from the header: the client sends no body
    at all and still reads the 413; a streamed (chunked) body is refused once it passes the limit."""
    host, port = "127.0.0.1", server.port
    connection = http.client.HTTPConnection(host, port, timeout=30)
    connection.putrequest("POST", "/act")
    connection.putheader("Content-Type", "application/json")
    connection.putheader("Content-Length", str(64 << 20))
    connection.endheaders()  # headers only: 64 MiB announced, none sent
    answer = connection.getresponse()
    one_line_error(answer.status, json.loads(answer.read()), 413, "over the server's limit of 1048576 bytes")
    connection.close()

    connection = http.client.HTTPConnection(host, port, timeout=30)
    chunks = (b" " * (256 << 10) for _ in range(6))  # 1.5 MiB in 256 KiB chunks, no Content-Length
    connection.request("POST", "/act", body=chunks, headers={"Content-Type": "application/json"},
                       encode_chunked=True)  # fmt: skip
    answer = connection.getresponse()
    one_line_error(answer.status, json.loads(answer.read()), 413, "over the server's limit")
    connection.close()


def test_a_port_in_use_is_one_error_line_exit_2(server: Server, tmp_path: Path) -> None:
    done = subprocess.run(
        [sys.executable, "-m", "progport.cli", "serve", "--port", str(server.port), *OPTIONS],
        capture_output=True, text=True, timeout=120, env=_env(tmp_path),
    )  # fmt: skip
    assert done.returncode == 2, done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: --port ") and "already in use" in lines[0], lines
    assert done.stdout == ""


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["--max-body-mb", "0"], "--max-body-mb: Input should be greater than 0"),
        (["--port", "70000"], "--port must be in [0, 65535], got 70000"),
        (["--host", "192.0.2.1"], "--host 192.0.2.1 --port 0: cannot listen there"),  # not this machine's
        (["--grounding", "gt", "--action", "heuristic"], "--grounding gt reads the simulator's segmentation"),
        (["--min-confidence", "1.5"], "min_confidence: expected a number in [0, 1]"),
        (["--threads", "100000"], "--threads must be at most"),
    ],
)
def test_bad_serve_options_are_one_error_line_before_the_policy_loads(
    capsys: pytest.CaptureFixture[str], args: list[str], needle: str
) -> None:
    refused(capsys, ["serve", "--port", "0", *args], needle)


def test_an_address_other_than_loopback_is_known_as_such() -> None:
    """What the warning on stderr is decided by (bound only, never listening here)."""
    from progport.pipeline.serve.run import bind

    for host, loopback in (("127.0.0.1", True), ("localhost", True), ("0.0.0.0", False)):
        bound = bind(host, 0)
        try:
            assert bound.loopback is loopback and bound.port > 0, host
            assert bound.url == f"http://{bound.host}:{bound.port}"
        finally:
            bound.sock.close()


def test_other_commands_do_not_import_fastapi() -> None:
    """The ``serve`` extra is imported by the serve command only, when it runs (not by ``progport --help``)."""
    probe = (
        "import sys; from progport.cli import build_app; build_app(); "
        "print(sorted(m for m in ('fastapi', 'uvicorn', 'starlette') if m in sys.modules))"
    )
    done = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, timeout=120, check=True)
    assert done.stdout.strip() == "[]"


def test_a_missing_serve_extra_is_one_error_line_naming_it(tmp_path: Path) -> None:
    """Without FastAPI importable, ``progport serve`` says ``pip install 'progport[serve]'`` (exit 2)."""
    probe = "import sys; sys.modules['fastapi'] = None; from progport.cli import main; main(['serve', '--port', '0'])"
    done = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, timeout=120,
                          env=_env(tmp_path))  # fmt: skip
    assert done.returncode == 2, done.stderr
    assert done.stderr.strip().splitlines() == [
        "error: progport serve needs fastapi, which is not installed (pip install 'progport[serve]')"
    ]


@pytest.mark.parametrize(
    "array",
    [
        np.arange(320 * 160, dtype="<f4").reshape(320, 160) / 1e5,
        np.asfortranarray(np.arange(320 * 160, dtype=">f8").reshape(320, 160)),
        np.zeros((320, 160), np.int16),
    ],
)
def test_npy_bytes_read_as_np_load_reads_the_file(array: np.ndarray) -> None:
    """``read_npy_bytes`` (the /act height decoder) gives ``np.load``'s array: byte order and Fortran
    order kept; a file cut short is one DataError."""
    from progport.errors import DataError
    from progport.io.arrays import read_npy_bytes

    data = npy_bytes(array)
    got = read_npy_bytes(data, "height", "fiu", "heights must be real numbers")
    assert got.dtype == array.dtype and got.shape == array.shape and np.array_equal(got, array)
    with pytest.raises(DataError, match="height: the header says shape"):
        read_npy_bytes(data[:-8], "height", "fiu", "heights must be real numbers")


def test_the_parse_cache_of_a_long_running_server_is_bounded(monkeypatch: pytest.MonkeyPatch) -> None:
    """Ever new instructions (a server's life) keep at most ``MAX_CACHED`` parses, the oldest dropped."""
    from progport.ccg import Parser, load_lexicon
    from progport.pipeline.rollout import parsing

    monkeypatch.setattr(parsing, "MAX_CACHED", 3)
    cache = parsing.InstructionCache(Parser(load_lexicon(None)))
    texts = [f"put the {c} block in the green bowl" for c in ("red", "blue", "yellow", "brown", "gray")]
    results = [cache.parse(t) for t in texts]
    assert list(cache._results) == texts[-3:]
    assert cache.parse(texts[-1]) is results[-1] and all(r.ok for r in results)


def test_sigint_stops_a_server_cleanly_exit_0(tmp_path: Path) -> None:
    """Ctrl-C (SIGINT) as SIGTERM: exit 0, one line saying so (here a server of its own)."""
    running = start_server(tmp_path)
    try:
        assert request(running.url, "/health")[0] == 200
        running.process.send_signal(signal.SIGINT)
        _, err = running.process.communicate(timeout=30)
    finally:
        if running.process.poll() is None:
            running.process.kill()
    assert running.process.returncode == 0, err
    assert err.strip() == "stopped (SIGINT)", err


def test_sigterm_stops_the_server_cleanly_exit_0(server: Server) -> None:
    """Last of the module: SIGTERM ends the server with exit 0, no traceback, the port released."""
    assert request(server.url, "/health")[0] == 200
    server.process.send_signal(signal.SIGTERM)
    _, err = server.process.communicate(timeout=30)
    assert server.process.returncode == 0, err
    assert err.strip() == "stopped (SIGTERM)", err
    time.sleep(0.1)
    with pytest.raises(urllib.error.URLError):
        urllib.request.urlopen(server.url + "/health", timeout=5)
