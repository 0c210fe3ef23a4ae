"""Genomes shipped with the package (package data), addressable by name or by file path."""

from __future__ import annotations

from importlib import resources
from pathlib import Path

import numpy as np

from aem_behavior.genome import GenomeError, load_genome, parse_genome

SUFFIX = ".genome"


def list_genomes() -> list[str]:
    """Names of the shipped genomes."""
    folder = resources.files("aem_behavior") / "genomes"
    return sorted(p.name[: -len(SUFFIX)] for p in folder.iterdir() if p.name.endswith(SUFFIX))


def builtin_genome(name: str) -> np.ndarray:
    """A shipped genome by name, e.g. 'wall_following'."""
    resource = resources.files("aem_behavior") / "genomes" / f"{name}{SUFFIX}"
    if not resource.is_file():
        raise GenomeError(f"no built-in genome {name!r}; available: {', '.join(list_genomes())}")
    return parse_genome(resource.read_text(encoding="utf-8"), source=f"built-in genome {name!r}")


def resolve_genome(name_or_path: str | Path) -> np.ndarray:
    """A shipped genome name, or the path of a genome file."""
    text = str(name_or_path)
    if text.endswith(SUFFIX) or "/" in text or Path(text).exists():
        return load_genome(text)
    return builtin_genome(text)
