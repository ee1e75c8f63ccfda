"""The local work pools (``progport.runners``): results as units finish, reruns after a worker dies, clear errors; Ray stays unimported."""

from __future__ import annotations

import subprocess
import sys
import threading
from contextlib import closing
from pathlib import Path

import pytest

from progport.errors import ConfigError
from progport.runners import PoolConfig, ProcessPool, WorkerLost, WorkPool, open_pool
from progport.testing.units import AlwaysDie, DieOn, DieOnce, refuse_three, square


def test_serial_and_pool_give_every_result() -> None:
    with open_pool(PoolConfig()) as serial:
        assert isinstance(serial, WorkPool) and serial.kind == "serial"
        assert list(serial.map(square, range(5))) == [(i, i * i) for i in range(5)]
    with open_pool(PoolConfig(workers=2)) as pool:
        assert pool.kind == "local" and pool.slots == 2
        assert sorted(pool.map(square, range(7), in_flight=3)) == [(i, i * i) for i in range(7)]


def test_a_closed_pool_leaves_no_thread_behind() -> None:
    before = set(threading.enumerate())
    with ProcessPool(2) as pool, closing(pool.map(square, range(100), in_flight=2)) as results:
        next(results)  # stopped early, as on Ctrl-C: workers busy, units queued
    left = [thread for thread in set(threading.enumerate()) - before if thread.is_alive()]
    assert not left, left  # the pool's manager thread would race the interpreter's exit


def test_units_are_pulled_lazily_and_an_early_stop_cancels_the_rest() -> None:
    pulled: list[int] = []

    def units() -> object:
        for i in range(1000):
            pulled.append(i)
            yield i

    with ProcessPool(2) as pool, closing(pool.map(square, units(), in_flight=2)) as results:  # type: ignore[arg-type]
        first = [next(results) for _ in range(3)]
    assert len(first) == 3 and len(pulled) <= 6


def test_a_unit_whose_worker_died_runs_again(tmp_path: Path) -> None:
    with ProcessPool(2, retries=2) as pool:
        assert sorted(pool.map(DieOnce(tmp_path), range(4))) == [(i, i) for i in range(4)]
    assert len(list(tmp_path.glob("ran-*"))) == 4


def test_the_unit_that_kills_its_worker_is_the_one_given_up() -> None:
    # The pool cannot tell which unit in flight killed it; the death is charged only to a lone unit.
    with ProcessPool(2, retries=1) as pool, pytest.raises(WorkerLost, match=r"times it ran 5 on its own"):
        list(pool.map(DieOn(5), range(10), in_flight=4))


def test_a_unit_that_always_kills_its_worker_is_given_up() -> None:
    with ProcessPool(1, retries=1) as pool, pytest.raises(WorkerLost, match="died each of the 2 times"):
        list(pool.map(AlwaysDie(), [7]))


@pytest.mark.parametrize("workers", [1, 2])
def test_an_error_of_the_unit_itself_reaches_the_caller_unretried(workers: int) -> None:
    with open_pool(PoolConfig(workers=workers)) as pool, pytest.raises(ConfigError, match="three"):
        list(pool.map(refuse_three, range(6)))


@pytest.mark.parametrize(
    ("config", "message"),
    [
        (PoolConfig(kind="dask"), "unknown executor 'dask' (valid: local, ray)"),
        (PoolConfig(workers=0), "--workers must be at least 1, got 0"),
        (PoolConfig(address="ray://head:10001"), "--ray-address needs --executor ray"),
    ],
)
def test_bad_executor_options(config: PoolConfig, message: str) -> None:
    with pytest.raises(ConfigError, match=message.replace("(", r"\(").replace(")", r"\)")):
        config.check()


def test_a_cluster_address_that_nobody_answers_fails_at_once() -> None:
    pytest.importorskip("ray")
    with pytest.raises(ConfigError, match=r"--ray-address 127.0.0.1:1: nothing answers at 127.0.0.1:1"):
        PoolConfig(kind="ray", address="127.0.0.1:1").check()


def test_missing_ray_is_one_line_with_the_install_command(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "ray", None)  # importlib.util.find_spec("ray") is None: not installed
    with pytest.raises(
        ConfigError, match=r"needs Ray, which is not installed: pip install 'progport\[ray\]'"
    ):
        PoolConfig(kind="ray").check()


PROBE = """
import sys
import threading
from progport.cli import build_app
import progport.tasks.demos, progport.pipeline.rollout.units, progport.pipeline.evaluation.evaluate
import progport.pipeline.training.run, progport.pipeline.training.ddp
build_app()
print("ray" in sys.modules)
"""


def test_ray_is_imported_only_when_chosen() -> None:
    done = subprocess.run(
        [sys.executable, "-c", PROBE], capture_output=True, text=True, timeout=120, check=True
    )
    assert done.stdout.strip().splitlines()[-1] == "False"


HIDDEN_RAY = "import sys; sys.modules['ray'] = None; from progport.cli import main; main(sys.argv[1:])"


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["demos", "packing-shapes", "--n", "2", "--executor", "ray"], "pip install 'progport[ray]'"),
        (["run", "packing-shapes", "--episodes", "1", "--executor", "ray"], "pip install 'progport[ray]'"),
        (
            ["demos", "packing-shapes", "--n", "2", "--ray-address", "auto"],
            "--ray-address needs --executor ray",
        ),
        (["train", "--tasks", "packing-shapes", "--nproc", "0"], "Invalid value for '--nproc'"),
        (
            ["train", "--tasks", "packing-shapes", "--nproc", "3", "--batch", "4"],
            "does not split evenly over 3",
        ),
        (["train", "--tasks", "packing-shapes", "--nproc", "2", "--device", "cuda"], "cuda"),
    ],
)
def test_bad_scale_out_input_is_one_line_before_any_work(
    args: list[str], message: str, tmp_path: Path
) -> None:
    out = tmp_path / "out"
    where = ["--out", str(out)] if args[0] in ("demos", "train") else []
    env = {"PROGPORT_CACHE": str(tmp_path / "cache"), "PATH": "/usr/bin:/bin"}
    done = subprocess.run(
        [sys.executable, "-c", HIDDEN_RAY, *args, *where],
        capture_output=True, text=True, timeout=120, env=env, check=False,
    )  # fmt: skip
    assert done.returncode == 2, done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and message in lines[0], lines
    assert not out.exists()
