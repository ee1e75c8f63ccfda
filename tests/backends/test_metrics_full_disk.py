"""A full disk while a row is appended to ``metrics.csv`` (or an episode log) names the file and leaves
only whole lines (issue 27, round 3, item A1): real ENOSPC from ``/dev/full`` and from a small tmpfs."""

from __future__ import annotations

import errno
import subprocess
from collections.abc import Iterator
from pathlib import Path

import pytest

from progport.backends.action.transporter.config import TransporterConfig, TransporterTrainConfig
from progport.backends.action.transporter.metrics import read_metrics
from progport.backends.action.transporter.trainer import Trainer
from progport.cli import _os_error
from progport.io.atomic import append_line
from progport.testing.synthetic_transporter import SyntheticKitting

SMALL = TransporterConfig(
    height=16, width=16, n_rotations=1, crop_size=8, widths=(4,), blocks_per_level=1, embed_dim=2
)


@pytest.fixture
def two_pages(tmp_path: Path) -> Iterator[Path]:
    """An 8 KiB tmpfs: run.json and metrics.csv take a page each, then a row no longer fits (about 48 rows)."""
    path = tmp_path / "small"
    path.mkdir()
    done = subprocess.run(
        ["mount", "-t", "tmpfs", "-o", "size=8k", "tmpfs", str(path)], capture_output=True, text=True, check=False
    )
    if done.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {done.stderr.strip()}")
    try:
        yield path
    finally:
        subprocess.run(["umount", "-l", str(path)], capture_output=True, check=False)


def test_an_append_to_a_full_device_names_the_file(tmp_path: Path) -> None:
    if not Path("/dev/full").exists():
        pytest.skip("no /dev/full here")
    link = tmp_path / "metrics.csv"
    link.symlink_to("/dev/full")  # append_line writes through it (never replaces it)
    with pytest.raises(OSError) as caught:
        append_line(link, b"1,2.0\n")
    assert caught.value.errno == errno.ENOSPC
    assert caught.value.filename == str(link)
    assert _os_error(caught.value) == f"cannot write {link}: No space left on device"


def test_a_full_disk_during_training_names_metrics_csv_and_keeps_whole_rows(two_pages: Path) -> None:
    schedule = TransporterTrainConfig(
        iterations=200, batch_size=1, checkpoint_every=200, log_every=1, seed=1, augment=False
    )
    out = two_pages / "run"
    trainer = Trainer(SMALL, schedule, SyntheticKitting(SMALL), out, progress=False)
    with pytest.raises(OSError) as caught:
        trainer.run()
    metrics = out / "metrics.csv"
    assert caught.value.errno == errno.ENOSPC
    assert _os_error(caught.value) == f"cannot write {metrics}: No space left on device"
    text = metrics.read_text()
    assert text.endswith("\n")  # the row that did not fit was taken back: no torn line
    rows = read_metrics(metrics)
    assert [int(row["iteration"]) for row in rows] == list(range(1, len(rows) + 1))
    assert len(text.splitlines()) == len(rows) + 1  # the header and whole rows only
    assert 10 < len(rows) < 200


def test_a_ranks_full_disk_reaches_the_cli_as_the_file_it_names() -> None:
    # With --nproc N the append runs in a spawned rank; its OSError was reported as a crash (a traceback).
    from progport.pipeline.training.launch import _outcome

    report = ("oserror", (errno.ENOSPC, "No space left on device", "/r/metrics.csv"))
    with pytest.raises(OSError) as caught:
        _outcome({0: ("ok", {}), 1: report}, [])
    assert _os_error(caught.value) == "cannot write /r/metrics.csv: No space left on device"
