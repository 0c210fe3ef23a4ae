"""The fast evaluator: a whole GA generation in one call of the compiled batch kernel.

An evaluation of individual ``i`` of generation ``g`` runs, in every environment ``j`` of the
training set, a training run (phase 0) and a test run (phase 1). Episode ``(g, i, j, phase)``
uses the trial seed and the episode index ``khepera_sim.noise.episode_index(g, i, j, phase)``,
so its noise, and therefore its action sequence, is the one the reference simulator (and the
ROS graph) produces for the same seed and index. The fitness is
:func:`aem_evolver.fitness.fitness` of those runs. Nothing depends on the number of kernel
threads or on how the episodes are batched.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numba
import numpy as np

from aem_evolver import kernel
from aem_evolver.batch import BatchResult, PackedEnvironments, run_episodes
from aem_evolver.fitness import EpisodeOutcome, Fitness, fitness
from aem_recognizer.chain_code import PaddingLike, as_padding
from khepera_sim.environment import Environment
from khepera_sim.noise import episode_index
from khepera_sim.simulator import SimParams

TRAIN = 0
"""Phase of the training run (its chain code becomes a case)."""
TEST = 1
"""Phase of the test run (classified against the training cases)."""
PHASES = (TRAIN, TEST)


@dataclass(frozen=True, eq=False)
class KernelEpisode:
    """One episode run by the kernel: where, with which noise, and what happened."""

    environment: str
    label: str
    phase: int
    seed: int
    episode: int
    actions: np.ndarray  # uint8 symbols 1..4
    escaped: bool
    homed: bool
    trace: np.ndarray | None  # true poses (x, y, heading), (length + 1, 3), when recorded

    @property
    def length(self) -> int:
        return int(self.actions.size)

    @property
    def outcome(self) -> EpisodeOutcome:
        """The episode as the fitness function sees it."""
        return EpisodeOutcome(self.actions, self.escaped, self.homed)


@dataclass(frozen=True, eq=False)
class IndividualEpisodes:
    """Every episode of one evaluation (``train[j]``, ``test[j]`` ran in environment j)."""

    train: tuple[KernelEpisode, ...]
    test: tuple[KernelEpisode, ...]
    fitness: Fitness


def _check_threads(threads: int | None) -> int | None:
    if threads is None:
        return None
    limit = numba.config.NUMBA_NUM_THREADS
    if isinstance(threads, bool) or not isinstance(threads, (int, np.integer)) or not (
            1 <= threads <= limit):
        raise ValueError(f'threads must be an integer in 1..{limit} (NUMBA_NUM_THREADS), '
                         f'got {threads!r}')
    return int(threads)


class FastEvaluator:
    """Whole-generation ``evaluate(population, generation) -> list[Fitness]`` on the kernel.

    ``environments[j]`` has class ``labels[j]``; ``seed`` is the trial seed (the noise stream's
    seed). ``threads`` is the kernel's thread count during each call (None: numba's current
    setting); the results are the same for any count.
    """

    def __init__(
        self,
        environments: Sequence[Environment],
        labels: Sequence[str],
        seed: int,
        sim_params: SimParams,
        s_max: int = 2000,
        home_radius: float = 0.1,
        padding: PaddingLike = 'zeros',
        threads: int | None = None,
    ) -> None:
        environments = tuple(environments)
        labels = tuple(labels)
        if not environments:
            raise ValueError('FastEvaluator needs at least one environment')
        if len(labels) != len(environments):
            raise ValueError(f'FastEvaluator needs one label per environment: '
                             f'{len(environments)} environments, {len(labels)} labels')
        for index, env in enumerate(environments):
            if not isinstance(env, Environment):
                raise TypeError(f'environments[{index}] is a {type(env).__name__}, '
                                f'expected khepera_sim.environment.Environment')
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
            raise ValueError(f'seed must be a non-negative integer, got {seed!r}')
        if not isinstance(sim_params, SimParams):
            raise TypeError(f'sim_params must be a SimParams, got {type(sim_params).__name__}')
        if isinstance(s_max, bool) or not isinstance(s_max, (int, np.integer)) or s_max < 1:
            raise ValueError(f's_max must be a positive integer, got {s_max!r}')
        if isinstance(home_radius, bool) or not home_radius > 0:
            raise ValueError(f'home_radius must be > 0 (m), got {home_radius!r}')
        self.environments = environments
        self.labels = labels
        self.seed = int(seed)
        self.sim_params = sim_params
        self.s_max = int(s_max)
        self.home_radius = float(home_radius)
        self.padding = as_padding(padding)
        self.threads = _check_threads(threads)
        self.names = tuple(env.name for env in environments)
        self._packed = PackedEnvironments.pack(environments)

    @property
    def episodes_per_individual(self) -> int:
        return 2 * len(self.environments)

    def _run(self, genomes: np.ndarray, generation: int, individuals: Sequence[int],
             record_trace: bool) -> BatchResult:
        """Run every (individual, environment, phase) episode of ``genomes`` in one batch.

        Row r of ``genomes`` is individual ``individuals[r]``; episode e of the batch is row
        ``e // (2 n_env)``, environment ``(e // 2) % n_env``, phase ``e % 2``.
        """
        n_env = len(self.environments)
        genome_of, env_of, episodes = [], [], []
        for row, individual in enumerate(individuals):
            for env in range(n_env):
                for phase in PHASES:
                    genome_of.append(row)
                    env_of.append(env)
                    episodes.append(episode_index(generation, individual, env, phase))
        previous = numba.get_num_threads()
        if self.threads is not None:
            kernel.set_threads(self.threads)
        try:
            return run_episodes(
                genomes, self._packed, genome_of, env_of, [self.seed] * len(episodes),
                episodes, params=self.sim_params, s_max=self.s_max,
                home_radius=self.home_radius, record_trace=record_trace,
            )
        finally:
            kernel.set_threads(previous)

    def _fitness(self, result: BatchResult, row: int) -> Fitness:
        first = row * self.episodes_per_individual
        outcomes = [EpisodeOutcome(result.sequence(e), result.escaped[e], result.homed[e])
                    for e in range(first, first + self.episodes_per_individual)]
        return fitness(outcomes[TRAIN::2], outcomes[TEST::2], self.labels, self.s_max,
                       self.padding)

    def __call__(self, population: np.ndarray, generation: int) -> list[Fitness]:
        """Score every row of ``population`` (individual i = row i) in generation ``generation``."""
        population = np.asarray(population)
        if population.ndim != 2:
            raise ValueError(f'population must be a 2-D array of genomes, got shape '
                             f'{population.shape}')
        if len(population) == 0:
            return []
        result = self._run(population, generation, range(len(population)), False)
        return [self._fitness(result, row) for row in range(len(population))]

    def episodes(self, genome: np.ndarray, generation: int, individual: int,
                 record_trace: bool = True) -> IndividualEpisodes:
        """Re-run the evaluation of ``genome`` as individual ``individual`` of ``generation``.

        The episodes and the fitness are the ones ``__call__`` computed for that individual.
        """
        result = self._run(np.asarray(genome)[None, :], generation, [individual], record_trace)
        runs: list[KernelEpisode] = []
        for e in range(self.episodes_per_individual):
            env, phase = divmod(e, 2)
            length = int(result.lengths[e])
            runs.append(KernelEpisode(
                environment=self.names[env], label=self.labels[env], phase=phase,
                seed=self.seed, episode=episode_index(generation, individual, env, phase),
                actions=result.sequence(e).copy(), escaped=bool(result.escaped[e]),
                homed=bool(result.homed[e]),
                trace=None if result.traces is None else result.traces[e, : length + 1].copy(),
            ))
        return IndividualEpisodes(train=tuple(runs[TRAIN::2]), test=tuple(runs[TEST::2]),
                                  fitness=self._fitness(result, 0))
