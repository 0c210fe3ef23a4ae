"""The GA's whole-generation evaluate, run through the ROS graph (simulator, behaviour, recogniser).

Slow (every action is a round of DDS messages) but it is what a real robot would need. It
runs exactly the episodes the fast evaluator runs (same seed, same episode indices), stores
the training runs as cases and classifies the test runs through the recogniser's services.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, fields

import numpy as np

from aem_evolver.episode_client import EpisodeClient, GraphEpisode, GraphError
from aem_evolver.fitness import EpisodeOutcome, Fitness, fitness
from khepera_sim.environment import Environment, list_environments
from khepera_sim.noise import episode_index
from khepera_sim.simulator import SimParams

TRAINING, TEST = 0, 1


@dataclass(frozen=True)
class GraphEvaluation:
    """One individual evaluated through the graph: its episodes, predictions and fitness."""

    training: tuple[GraphEpisode, ...]
    test: tuple[GraphEpisode, ...]
    predicted: tuple[str, ...]
    fitness: Fitness


def graph_settings(
    sim_params: SimParams, s_max: int, home_radius: float, padding: str
) -> tuple[dict, dict, dict]:
    """The simulator, behaviour and recogniser parameters that make the graph run these
    episodes exactly as the kernel does."""
    sim = {field.name: getattr(sim_params, field.name) for field in fields(SimParams)}
    behavior = {
        "s_max": int(s_max),
        "home_radius": float(home_radius),
        "control_period": float(sim_params.control_period),
    }
    return sim, behavior, {"padding": str(padding)}


def environment_reference(environment: Environment) -> str:
    """What the simulator's reset service needs: a built-in name, or the file's path."""
    return environment.name if environment.name in list_environments() else environment.source


class GraphEvaluator:
    """evaluate(population, generation) through the graph; see the module docstring."""

    def __init__(
        self,
        client: EpisodeClient,
        environments: Sequence[Environment],
        labels: Sequence[str],
        seed: int,
        sim_params: SimParams | None = None,
        s_max: int = 2000,
        home_radius: float = 0.1,
        padding: str = "zeros",
        retries: int = 1,
    ) -> None:
        self.client = client
        self.references = [environment_reference(env) for env in environments]
        self.labels = list(labels)
        self.seed = seed
        self.s_max = s_max
        self.padding = padding
        self.retries = retries
        # The robot, noise and episode settings live in the nodes: make them this run's.
        client.configure(*graph_settings(sim_params or SimParams(), s_max, home_radius, padding))

    def _episode(self, reference: str, episode: int) -> GraphEpisode:
        for attempt in range(self.retries + 1):
            try:
                return self.client.run_episode(reference, self.seed, episode, self.s_max)
            except GraphError as error:
                if attempt == self.retries:
                    raise
                self.client.node.get_logger().warning(f"{error}; retrying the episode")
        raise AssertionError("unreachable")

    def evaluate_individual(
        self, genome: np.ndarray, generation: int, individual: int
    ) -> GraphEvaluation:
        """Train the recogniser on one run per environment, then classify a second run."""
        self.client.set_genome(genome)
        self.client.clear_cases()
        training, test, predicted = [], [], []
        for env, (reference, label) in enumerate(zip(self.references, self.labels)):
            run = self._episode(reference, episode_index(generation, individual, env, TRAINING))
            self.client.store_case(label, reference)
            training.append(run)
        for env, reference in enumerate(self.references):
            run = self._episode(reference, episode_index(generation, individual, env, TEST))
            predicted.append(self.client.classify()[0])
            test.append(run)
        score = fitness(
            [_outcome(run) for run in training],
            [_outcome(run) for run in test],
            self.labels,
            s_max=self.s_max,
            padding=self.padding,
            predicted=predicted,
        )
        return GraphEvaluation(tuple(training), tuple(test), tuple(predicted), score)

    def __call__(self, population: np.ndarray, generation: int) -> list[Fitness]:
        return [
            self.evaluate_individual(genome, generation, individual).fitness
            for individual, genome in enumerate(population)
        ]


def _outcome(run: GraphEpisode) -> EpisodeOutcome:
    return EpisodeOutcome(np.array(run.actions, dtype=np.uint8), run.escaped, run.homed)
