"""Test aid: run the progport CLI in this process and check it refused the input in one error line."""

from __future__ import annotations

import pytest

from progport.cli import main


def refused(capsys: pytest.CaptureFixture[str], args: list[str], *needles: str) -> str:
    """Run ``progport ARGS`` in this process; it must exit 2 with one ``error:`` line holding ``needles``."""
    with pytest.raises(SystemExit) as ended:
        main(args)
    err = capsys.readouterr().err
    assert ended.value.code == 2, err
    assert "Traceback" not in err, err
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: "), err
    for needle in needles:
        assert needle in lines[0], lines[0]
    return lines[0]
