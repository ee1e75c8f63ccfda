"""The tested version ranges of progport's heavy dependencies, checked before a backend imports them.

The ranges are read from progport's own installed metadata (``Requires-Dist``, i.e. pyproject.toml), so
they are written in one place; a version outside its range is a one-line ``DependencyError``.
"""

from __future__ import annotations

import re
from importlib import metadata

from packaging.requirements import InvalidRequirement, Requirement
from packaging.version import InvalidVersion, Version

from progport.errors import ConfigError

DISTRIBUTION = "progport"


class DependencyError(ConfigError):
    """An installed dependency is missing or outside the range progport was tested with."""


def canonical(name: str) -> str:
    """PEP 503 normal form of a distribution name (``open_clip_torch`` == ``open-clip-torch``)."""
    return re.sub(r"[-_.]+", "-", name).lower()


def declared_requirement(package: str, distribution: str = DISTRIBUTION) -> Requirement:
    """The requirement ``distribution`` declares on ``package`` (its first, unconditional one)."""
    try:
        lines = metadata.requires(distribution) or []
    except metadata.PackageNotFoundError:
        raise DependencyError(f"{distribution} is not installed; run pip install -e .") from None
    for line in lines:
        try:
            requirement = Requirement(line)
        except InvalidRequirement:
            continue
        if canonical(requirement.name) == canonical(package):
            return requirement
    raise DependencyError(f"{distribution} declares no requirement on {package}")


def range_text(requirement: Requirement) -> str:
    """The requirement's range lower bound first (``>=3.0,<5``), or ``any version``."""
    parts = sorted((str(spec) for spec in requirement.specifier), key=lambda spec: not spec.startswith(">"))
    return ",".join(parts) or "any version"


def check_installed(package: str, purpose: str, distribution: str = DISTRIBUTION) -> None:
    """Raise ``DependencyError`` naming ``package``, its installed version and the supported range."""
    requirement = declared_requirement(package, distribution)
    supported = range_text(requirement)
    advice = f"pip install '{requirement.name}{supported}'"
    try:
        installed = metadata.version(package)
    except metadata.PackageNotFoundError:
        raise DependencyError(
            f"{purpose} needs {package} {supported}, which is not installed ({advice})"
        ) from None
    try:
        version = Version(installed)
    except InvalidVersion:
        raise DependencyError(f"{purpose}: {package} reports an unreadable version {installed!r}") from None
    if not requirement.specifier.contains(version, prereleases=True):
        raise DependencyError(
            f"{purpose} supports {package} {supported}, but {package} {installed} is installed ({advice})"
        )
