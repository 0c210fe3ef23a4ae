"""The AEM fitness f = g + h + k of one behaviour (SPEC section 8, decoded).

One evaluation has a training run and a test run in each environment. ``g`` rewards escaping
and homing, ``h`` (only once ``g == 1``) the fraction of test runs recognised by 1-NN against
the training runs' chain codes, ``k`` (only once ``h == 1``) short test runs.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from aem_recognizer.chain_code import (
    PaddingLike,
    as_padding,
    chain_code,
    nearest_many,
    validate_actions,
)

S_MAX = 2000


@dataclass(frozen=True)
class Fitness:
    """f = g + h + k, its three terms, and the mean episode length of the evaluation."""

    f: float
    g: float
    h: float
    k: float
    mean_length: float

    def __post_init__(self) -> None:
        for name in ('f', 'g', 'h', 'k', 'mean_length'):
            object.__setattr__(self, name, float(getattr(self, name)))


@dataclass(frozen=True, eq=False)
class EpisodeOutcome:
    """One episode: the executed action symbols (1..4), whether it escaped and homed."""

    actions: np.ndarray
    escaped: bool
    homed: bool

    def __post_init__(self) -> None:
        actions = validate_actions(self.actions)
        actions.flags.writeable = False
        object.__setattr__(self, 'actions', actions)
        object.__setattr__(self, 'escaped', bool(self.escaped))
        object.__setattr__(self, 'homed', bool(self.homed))
        if self.homed and not self.escaped:
            raise ValueError('EpisodeOutcome: homed=True needs escaped=True '
                             '(a robot homes only after it has escaped)')

    @property
    def length(self) -> int:
        """Number of actions executed (S_i)."""
        return int(self.actions.size)

    def __eq__(self, other: object) -> bool:
        return (isinstance(other, EpisodeOutcome)
                and np.array_equal(self.actions, other.actions)
                and (self.escaped, self.homed) == (other.escaped, other.homed))

    __hash__ = None  # type: ignore[assignment]


def fitness(
    train: Sequence[EpisodeOutcome],
    test: Sequence[EpisodeOutcome],
    labels: Sequence[str],
    s_max: int = S_MAX,
    padding: PaddingLike = 'zeros',
    predicted: Sequence[str] | None = None,
) -> Fitness:
    """Score one evaluation: ``train[i]`` and ``test[i]`` ran in environment i of class labels[i].

    - g = (#escaped + #homed) / (2 * #episodes) over all training and test runs;
    - h = fraction of test runs whose 1-NN training case (chain codes, ``padding``) has the
      test run's class, if g == 1, else 0;
    - k = mean over test runs of (1 - S_i / s_max), if h == 1, else 0;
    - f = g + h + k; mean_length = mean length over all episodes.

    ``predicted[i]``, when given, is the class a recogniser (e.g. the ROS node) gave test run
    i; it replaces the 1-NN computed here.
    """
    n = len(labels)
    if n == 0:
        raise ValueError('fitness needs at least one environment (labels is empty)')
    if len(train) != n or len(test) != n:
        raise ValueError(f'fitness needs one training and one test run per environment: '
                         f'{n} labels, {len(train)} training runs, {len(test)} test runs')
    if isinstance(s_max, bool) or s_max < 1:
        raise ValueError(f's_max must be a positive integer, got {s_max!r}')
    mode = as_padding(padding)
    episodes = list(train) + list(test)
    for index, episode in enumerate(episodes):
        if not isinstance(episode, EpisodeOutcome):
            raise TypeError(f'episode {index} is a {type(episode).__name__}, '
                            f'expected EpisodeOutcome')
        if episode.length > s_max:
            phase, env = ('train', index) if index < n else ('test', index - n)
            raise ValueError(f'{phase}[{env}] has {episode.length} actions, more than '
                             f's_max = {s_max}')

    points = sum(e.escaped for e in episodes) + sum(e.homed for e in episodes)
    g = points / (2 * len(episodes))
    h = 0.0
    k = 0.0
    if points == 2 * len(episodes):
        if predicted is None:
            cases = [chain_code(e.actions) for e in train]
            queries = [chain_code(e.actions) for e in test]
            indices, _ = nearest_many(cases, queries, mode)
            predicted = [labels[int(j)] for j in indices]
        elif len(predicted) != n:
            raise ValueError(f'predicted has {len(predicted)} labels, expected {n}')
        correct = sum(predicted[i] == labels[i] for i in range(n))
        h = correct / n
        if correct == n:
            k = float(np.mean([1.0 - e.length / s_max for e in test]))
    mean_length = float(np.mean([e.length for e in episodes]))
    return Fitness(f=g + h + k, g=g, h=h, k=k, mean_length=mean_length)
