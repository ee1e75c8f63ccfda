"""docs/adding-a-task.md's claim: a new task is one file. Its example class, taken from the doc as it
stands, is installed as a one-file plugin package (a ``progport.tasks`` entry point) and checked."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

DOC = Path(__file__).resolve().parents[2] / "docs" / "adding-a-task.md"

CHECK = """
import json
from progport.pipeline.check_task import check_determinism, check_instructions
from progport.tasks.env import TabletopEnv
from progport.tasks.instruction_sets import templates
from progport.tasks.registry import get_task, task_names

instructions = check_instructions("block-in-bowl")
env = TabletopEnv("block-in-bowl", cache_dir={cache!r})
try:
    text = env.begin(0).observation.instruction
finally:
    env.close()
print(json.dumps({{
    "listed": "block-in-bowl" in task_names(),
    "module": get_task("block-in-bowl").__module__,
    "template": templates().get("block-in-bowl"),
    "instructions": [instructions.ok, instructions.detail],
    "instruction": text,
}}))
"""


def doc_example() -> str:
    """The first Python code block of docs/adding-a-task.md (the example task class)."""
    blocks = re.findall(r"^```python\n(.*?)^```$", DOC.read_text(encoding="utf-8"), re.S | re.M)
    assert blocks, f"{DOC} has no python code block"
    return blocks[0]


def install_plugin(site: Path, source: str) -> None:
    """A distribution with one module, ``block_in_bowl``, registered in the ``progport.tasks`` group."""
    (site / "block_in_bowl.py").write_text(source, encoding="utf-8")
    info = site / "block_in_bowl_task-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: block-in-bowl-task\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text("[progport.tasks]\nblock-in-bowl = block_in_bowl\n")


def test_the_docs_example_task_is_one_file_that_checks_and_resets(tmp_path: Path) -> None:
    site = tmp_path / "site"
    site.mkdir()
    install_plugin(site, doc_example())
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(site), os.environ.get("PYTHONPATH", "")])}
    code = CHECK.format(cache=str(tmp_path / "cache"))
    done = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=False, env=env
    )
    assert done.returncode == 0, done.stderr
    got = json.loads(done.stdout.strip().splitlines()[-1])
    assert got["listed"] and got["module"] == "block_in_bowl"
    assert got["template"] == "put the {pick_color} blocks in a {place_color} bowl"
    assert got["instructions"][0], got["instructions"][1]
    assert re.fullmatch(r"put the \w+ blocks in a \w+ bowl", got["instruction"]), got["instruction"]


def test_the_docs_example_with_an_unknown_word_is_named_by_check_task(tmp_path: Path) -> None:
    """``progport check-task`` names a declared word the lexicon lacks (exit 1, before any episode)."""
    site = tmp_path / "site"
    site.mkdir()
    source = doc_example().replace('words = ("put",', 'words = ("zorble", "put",')
    assert "zorble" in source
    install_plugin(site, source)
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(site), os.environ.get("PYTHONPATH", "")])}
    env["PROGPORT_CACHE"] = str(tmp_path / "cache")
    code = "from progport.cli import main; main()"
    done = subprocess.run(
        [sys.executable, "-c", code, "check-task", "block-in-bowl", "--seeds", "1", "--json"],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
        env=env,
    )
    assert done.returncode == 1, (done.stdout, done.stderr)
    first = json.loads(done.stdout.splitlines()[0])
    assert first["check"] == "instructions" and not first["ok"]
    assert first["detail"] == "the task's words 'zorble' are not in the lexicon (add entries)"
