"""Errors of the recording layer."""

from __future__ import annotations

from pathlib import Path


class EpisodeError(Exception):
    """An episode or store on disk cannot be used; the message names the file and the fix."""

    def __init__(self, path: Path | str, problem: str):
        self.path = Path(path)
        self.problem = problem
        super().__init__(f"{self.path}: {problem}")
