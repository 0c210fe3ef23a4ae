"""Labelled cases, 1-NN classification and the case-base file (SPEC section 6).

Pure core: no ROS. The file is JSON::

    {"format": "aem-case-base", "version": 1, "padding": "zeros",
     "cases": [{"label": "L", "environment": "L", "actions": "2233341"}, ...]}

`actions` is written in the compact digit form ('2233341'); `load` also accepts the symbol
form ('A2 A2 A3 ...'). Keys other than these are ignored, so a hand-written "comment" does
no harm. `save` replaces the file atomically.
"""

from __future__ import annotations

import json
import os
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from aem_recognizer.chain_code import (
    ActionsLike,
    Padding,
    PaddingLike,
    as_padding,
    chain_code,
    format_actions,
    nearest_many,
    parse_actions,
    validate_actions,
)
from khepera_sim.atomic_file import atomic_write

FILE_FORMAT = 'aem-case-base'
FILE_VERSION = 1


class CaseBaseError(ValueError):
    """A case-base file that cannot be read, or a case base that cannot answer."""

    def __init__(self, message: str, path: str | None = None) -> None:
        super().__init__(message)
        self.path = path


class EmptyCaseBaseError(CaseBaseError):
    """Classification was asked of a case base with no cases."""


@dataclass(frozen=True)
class Case:
    """One stored episode: its class label, the environment it ran in, its actions."""

    label: str
    environment: str
    actions: tuple[int, ...]

    def __post_init__(self) -> None:
        if not isinstance(self.label, str):
            raise TypeError(f'case label must be a string, got {type(self.label).__name__}')
        if not self.label.strip():
            raise ValueError('case label must not be empty')
        if not isinstance(self.environment, str):
            raise TypeError(
                f'case environment must be a string, got {type(self.environment).__name__}')
        object.__setattr__(self, 'actions', tuple(validate_actions(self.actions).tolist()))

    def __len__(self) -> int:
        return len(self.actions)

    def vector(self) -> npt.NDArray[np.float64]:
        """Return the chain code of the case's actions."""
        return chain_code(self.actions)


@dataclass(frozen=True)
class Match:
    """The result of classifying one action sequence: the nearest case and its distance."""

    label: str
    environment: str
    distance: float
    index: int


class CaseBase:
    """Stored cases and 1-NN classification of new action sequences against them."""

    def __init__(self, padding: PaddingLike = Padding.ZEROS, cases: Iterable[Case] = ()
                 ) -> None:
        self._padding = as_padding(padding)
        self._cases: list[Case] = []
        self._vectors: list[npt.NDArray[np.float64]] = []
        for case in cases:
            self.add_case(case)

    @property
    def padding(self) -> Padding:
        """The padding used to compare vectors of different length."""
        return self._padding

    @property
    def cases(self) -> tuple[Case, ...]:
        """The stored cases, in insertion order (the order of `Match.index`)."""
        return tuple(self._cases)

    def __len__(self) -> int:
        return len(self._cases)

    def __repr__(self) -> str:
        return f'CaseBase(padding={self._padding.value!r}, cases={len(self._cases)})'

    def add(self, label: str, environment: str, actions: ActionsLike) -> Case:
        """Store a case and return it; raises ValueError/TypeError on a bad field."""
        return self.add_case(Case(label, environment, actions))  # type: ignore[arg-type]

    def add_case(self, case: Case) -> Case:
        """Store an existing `Case` and return it."""
        if not isinstance(case, Case):
            raise TypeError(f'expected a Case, got {type(case).__name__}')
        vector = case.vector()
        vector.flags.writeable = False
        self._cases.append(case)
        self._vectors.append(vector)
        return case

    def clear(self) -> None:
        """Remove every case."""
        self._cases.clear()
        self._vectors.clear()

    def classify(self, actions: ActionsLike) -> Match:
        """Return the nearest case to the chain code of `actions` (ties: lowest index)."""
        return self.classify_many([actions])[0]

    def classify_many(self, sequences: Sequence[ActionsLike]) -> list[Match]:
        """Classify several action sequences in one batch."""
        if not self._cases:
            raise EmptyCaseBaseError(
                'cannot classify: the case base is empty (store or load cases first)')
        queries = [chain_code(actions) for actions in sequences]
        if not queries:
            return []
        indices, distances = nearest_many(self._vectors, queries, self._padding)
        return [self._match(int(i), float(d)) for i, d in zip(indices, distances, strict=True)]

    def _match(self, index: int, dist: float) -> Match:
        case = self._cases[index]
        return Match(case.label, case.environment, dist, index)

    # --- persistence ----------------------------------------------------------------------

    def to_document(self) -> dict[str, Any]:
        """Return the JSON document `save` writes."""
        return {
            'format': FILE_FORMAT,
            'version': FILE_VERSION,
            'padding': self._padding.value,
            'cases': [
                {'label': c.label, 'environment': c.environment,
                 'actions': format_actions(c.actions, compact=True)}
                for c in self._cases
            ],
        }

    def save(self, path: str | os.PathLike[str]) -> None:
        """Write the case base to `path` atomically.

        The document goes to a new temporary file in the same directory, is flushed and
        fsynced, then renamed over `path`. On any failure the previous file is untouched,
        the temporary file is removed and the error (usually OSError) propagates.
        """
        document = self.to_document()
        with atomic_write(path) as stream:
            json.dump(document, stream, indent=1)
            stream.write('\n')

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> CaseBase:
        """Read a case base written by `save`; the padding comes from the file.

        Raises CaseBaseError naming the file and the problem for a corrupt, truncated,
        foreign, unsupported or malformed file, and OSError when it cannot be read.
        """
        name = os.fspath(path)
        raw = Path(path).read_bytes()
        try:
            text = raw.decode('utf-8')
        except UnicodeDecodeError as exc:
            raise _error(name, f'not UTF-8 text ({exc.reason} at byte {exc.start})') from None
        try:
            document = json.loads(text)
        except json.JSONDecodeError as exc:
            if not text.strip():
                problem = 'the file is empty'
            elif exc.pos >= len(text.rstrip()) or exc.msg.startswith('Unterminated'):
                problem = f'the JSON ends unexpectedly (truncated file?): {exc.msg}'
            else:
                problem = (f'not valid JSON (corrupt file?): {exc.msg} at line {exc.lineno} '
                           f'column {exc.colno}')
            raise _error(name, problem) from None
        return cls.from_document(document, name)

    @classmethod
    def from_document(cls, document: Any, name: str = '<document>') -> CaseBase:
        """Build a case base from a parsed document; `name` is used in error messages."""
        if not isinstance(document, dict):
            raise _error(name, f'expected a JSON object at the top level, got '
                               f'{_json_type(document)}')
        file_format = document.get('format')
        if file_format != FILE_FORMAT:
            shown = 'missing' if 'format' not in document else repr(file_format)
            raise _error(name, f'not a case-base file: "format" is {shown}, '
                               f'expected {FILE_FORMAT!r}')
        version = document.get('version')
        if isinstance(version, bool) or not isinstance(version, int):
            raise _error(name, f'"version" must be an integer, got {_json_type(version)}')
        if version != FILE_VERSION:
            newer = ' (written by a newer release?)' if version > FILE_VERSION else ''
            raise _error(name, f'unsupported version {version}{newer}; this release reads '
                               f'version {FILE_VERSION}')
        padding = document.get('padding')
        if not isinstance(padding, str):
            raise _error(name, f'"padding" must be a string, got {_json_type(padding)}')
        try:
            mode = as_padding(padding)
        except ValueError as exc:
            raise _error(name, f'"padding": {exc}') from None
        entries = document.get('cases')
        if not isinstance(entries, list):
            raise _error(name, f'"cases" must be a list, got {_json_type(entries)}')
        base = cls(mode)
        for index, entry in enumerate(entries):
            base.add_case(_case_from_entry(entry, f'cases[{index}]', name))
        return base


def _case_from_entry(entry: Any, where: str, name: str) -> Case:
    if not isinstance(entry, dict):
        raise _error(name, f'{where} must be an object, got {_json_type(entry)}')
    fields = {}
    for key in ('label', 'environment', 'actions'):
        if key not in entry:
            raise _error(name, f'{where} has no "{key}"')
        if not isinstance(entry[key], str):
            raise _error(name, f'{where}.{key} must be a string, got '
                               f'{_json_type(entry[key])}')
        fields[key] = entry[key]
    try:
        actions = parse_actions(fields['actions'])
    except ValueError as exc:
        raise _error(name, f'{where}.actions: {exc}') from None
    try:
        return Case(fields['label'], fields['environment'], actions)
    except (TypeError, ValueError) as exc:
        raise _error(name, f'{where}: {exc}') from None


def _error(name: str, problem: str) -> CaseBaseError:
    return CaseBaseError(f'cannot load case base {name!r}: {problem}', path=name)


def _json_type(value: Any) -> str:
    if value is None:
        return 'null (or missing)'
    if isinstance(value, bool):
        return f'boolean {value}'.lower()
    names = {dict: 'object', list: 'list', str: 'string', int: 'integer', float: 'number'}
    kind = names.get(type(value), type(value).__name__)
    return f'{kind} {value!r}' if isinstance(value, (str, int, float)) else kind


