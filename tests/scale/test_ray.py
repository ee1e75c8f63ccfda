"""A real local Ray instance (2 CPUs, started once for the module): Ray writes the bytes local workers write.

The instance is started in this process; executors opened here use it as it is (and leave it
running), and the CLI runs of the module join it with ``--ray-address``, so Ray starts once. Its
workers inherit ``PROGPORT_CACHE`` from this process, set before the start.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from progport.errors import ConfigError
from progport.runners import PoolConfig, ProcessPool, RayPool, WorkerLost, open_pool
from progport.tasks.demos import DemoConfig, generate
from progport.testing.units import AlwaysDie, DieOnce, refuse_three, square

TASK = "packing-shapes"


@pytest.fixture(scope="module")
def cluster(tmp_path_factory: pytest.TempPathFactory) -> Iterator[dict[str, Any]]:
    import ray

    cache = str(tmp_path_factory.mktemp("ray-cache"))
    before = os.environ.get("PROGPORT_CACHE")
    os.environ["PROGPORT_CACHE"] = cache  # the workers Ray starts inherit it
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        yield {"address": ray.get_runtime_context().gcs_address, "cache": cache}
    finally:
        ray.shutdown()
        if before is None:
            os.environ.pop("PROGPORT_CACHE", None)
        else:
            os.environ["PROGPORT_CACHE"] = before


def _files(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir()) if not p.name.startswith(".")}


def test_ray_tasks_rerun_dead_workers_and_hand_errors_back(cluster: dict[str, Any], tmp_path: Path) -> None:
    import ray

    with open_pool(PoolConfig(kind="ray", retries=2)) as pool:
        assert isinstance(pool, RayPool) and pool.slots == 2  # the instance's CPUs
        assert sorted(pool.map(square, range(6))) == [(i, i * i) for i in range(6)]
        assert sorted(pool.map(DieOnce(tmp_path), range(2))) == [(0, 0), (1, 1)]
        with pytest.raises(ConfigError, match="three is not allowed"):
            list(pool.map(refuse_three, range(5)))
    assert ray.is_initialized()  # an instance the executor did not start is left running


@pytest.mark.slow
def test_ray_gives_up_on_a_unit_that_always_kills_its_worker(cluster: dict[str, Any]) -> None:
    with open_pool(PoolConfig(kind="ray", retries=1)) as pool, pytest.raises(WorkerLost):
        list(pool.map(AlwaysDie(), [3]))


@pytest.fixture(scope="module")
def local_demos(cluster: dict[str, Any], tmp_path_factory: pytest.TempPathFactory) -> Path:
    """4 train demos of packing-shapes by two local worker processes."""
    config = DemoConfig(
        task=TASK, split="train", n=4, out=tmp_path_factory.mktemp("local"), cache_dir=cluster["cache"]
    )
    with ProcessPool(2) as pool:
        assert generate(config, pool=pool).episodes == 4
    return config.folder


def test_demos_on_ray_are_byte_identical_and_resume(
    cluster: dict[str, Any], local_demos: Path, tmp_path: Path
) -> None:
    config = DemoConfig(task=TASK, split="train", n=4, out=tmp_path, cache_dir=cluster["cache"])
    seen: list[tuple[int, int]] = []
    with open_pool(PoolConfig(kind="ray", workers=2)) as pool:
        summary = generate(config, lambda done, tried: seen.append((done, tried)), pool)
        assert summary.episodes == 4 and seen[-1] == (4, summary.attempts)
        assert _files(config.folder) == _files(local_demos)
        # As after a killed driver: progress.json lists an attempt whose episode file is gone.
        kept = sorted(config.folder.glob("episode-*.npz"))
        kept[-1].unlink()
        assert generate(config, pool=pool).episodes == 4
    assert _files(config.folder) == _files(local_demos)


def _progport(*args: str, cache: str, ray_address: str | None = None) -> subprocess.CompletedProcess[str]:
    env = {"PROGPORT_CACHE": cache, "PATH": "/usr/bin:/bin", "OMP_NUM_THREADS": "1"}
    if ray_address is not None:
        env["RAY_ADDRESS"] = ray_address
    return subprocess.run(
        [sys.executable, "-m", "progport.cli", *args],
        capture_output=True,
        text=True,
        timeout=600,
        env=env,
        check=False,
    )


@pytest.mark.slow
def test_cli_demos_run_and_eval_on_ray(cluster: dict[str, Any], local_demos: Path, tmp_path: Path) -> None:
    ray_at = ["--executor", "ray", "--ray-address", cluster["address"]]
    cache = cluster["cache"]
    demos = _progport("demos", TASK, "--split", "train", "--n", "4", "--out", str(tmp_path), "--workers", "2",
                      *ray_at, "--json", cache=cache)  # fmt: skip
    assert demos.returncode == 0, demos.stderr
    assert json.loads(demos.stdout.strip().splitlines()[-1])["episodes"] == 4
    assert _files(tmp_path / f"{TASK}-train") == _files(local_demos)

    run = ["run", TASK, "--episodes", "2", "--json"]  # on Ray: the cluster named by $RAY_ADDRESS
    here = _progport(*run, cache=cache)
    there = _progport(*run, "--executor", "ray", cache=cache, ray_address=cluster["address"])
    assert here.returncode == 0 and there.returncode == 0, there.stderr
    assert there.stdout.strip().splitlines()[-1] == here.stdout.strip().splitlines()[-1]

    from progport.backends.action.transporter.backend import default_checkpoint

    shipped = default_checkpoint()
    if shipped is None:
        return
    evaluate = ["eval", str(shipped), "--tasks", TASK, "--episodes", "2", "--json"]
    here = _progport(*evaluate, "--out", str(tmp_path / "eval-local"), cache=cache)
    there = _progport(*evaluate, "--out", str(tmp_path / "eval-ray"), *ray_at, cache=cache)
    assert here.returncode == 0 and there.returncode == 0, there.stderr
    assert there.stdout.strip().splitlines()[-1] == here.stdout.strip().splitlines()[-1]
    log = tmp_path / "eval-ray" / "episodes-gt-test.jsonl"
    assert len(log.read_text().splitlines()) == 3  # the header and one line per episode
    again = _progport(*evaluate, "--out", str(tmp_path / "eval-ray"), *ray_at, cache=cache)  # all recorded
    assert again.stdout.strip().splitlines()[-1] == here.stdout.strip().splitlines()[-1]
    assert len(log.read_text().splitlines()) == 3
