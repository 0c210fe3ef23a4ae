"""Reproduce the paper's four experiments (every training set, 20 trials) and tabulate them.

Usage: .venv/bin/python scripts/reproduce.py [--out out/reproduction] [--workers 1]
       .venv/bin/python scripts/reproduce.py --table-only   # rebuild docs/reproduction.md

Runs `aem evolve` for every set of exp1..exp4 (fast evaluator, no graph replay), then
writes docs/reproduction.md and the table between the README's reproduction markers, and
copies each run's trace and fitness figures to docs/figures/. A run already finished in --out is kept (resumable).
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
import time
from pathlib import Path

from aem_evolver.experiment import load_experiment

ROOT = Path(__file__).resolve().parent.parent
PAPER_GN = {("exp3", 1): "13", ("exp4", 1): "15"}
PAPER_NOTE = {
    "exp1": "found within few generations",
    "exp2": "solved; GN higher than Exp-1",
}


def run_set(experiment: str, index: int, out: Path, workers: int) -> float:
    directory = out / f"{experiment}-set{index}"
    if (directory / "summary.json").is_file():
        return 0.0
    command = [
        str(Path(sys.executable).parent / "aem"), "evolve", "--experiment", experiment,
        "--set", str(index), "--workers", str(workers), "--replay", "none", "--no-progress",
    ]
    command += ["--resume", str(directory)] if directory.exists() else ["--out", str(directory)]
    start = time.perf_counter()
    subprocess.run(command, check=True, stdout=subprocess.DEVNULL)
    return time.perf_counter() - start


def table(out: Path) -> str:
    lines = [
        (
            "| experiment | set | environments | success | GN median | GN quartiles | max f "
            "| paper |"
        ),
        "|---|---:|---|---:|---:|---:|---:|---|",
    ]
    for name in ("exp1", "exp2", "exp3", "exp4"):
        experiment = load_experiment(name)
        for training_set in experiment.sets:
            path = out / f"{name}-set{training_set.index}" / "summary.json"
            if not path.is_file():
                continue
            summary = json.loads(path.read_text())
            quartiles = summary["gn_quartiles"]
            paper = PAPER_GN.get((name, training_set.index)) or PAPER_NOTE.get(name, "")
            lines.append(
                f"| {name} | {training_set.index} | {training_set.name} "
                f"| {100 * summary['success_rate']:.0f}% "
                f"| {'-' if summary['gn_median'] is None else summary['gn_median']} "
                f"| {'-' if quartiles is None else f'{quartiles[0]} / {quartiles[1]}'} "
                f"| {summary['max_fitness']:.3f} | {paper} |"
            )
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=ROOT / "out" / "reproduction")
    parser.add_argument("--workers", type=int, default=1)
    parser.add_argument("--table-only", action="store_true")
    args = parser.parse_args()
    if not args.table_only:
        for name in ("exp1", "exp2", "exp3", "exp4"):
            for training_set in load_experiment(name).sets:
                seconds = run_set(name, training_set.index, args.out, args.workers)
                print(f"{name} set {training_set.index}: {seconds:.0f} s", flush=True)
    figures = ROOT / "docs" / "figures"
    figures.mkdir(parents=True, exist_ok=True)
    for run in sorted(args.out.glob("exp*-set*")):
        for figure in ("traces.png", "fitness.png"):
            if (run / figure).is_file():
                shutil.copyfile(run / figure, figures / f"{run.name}-{figure}")
    text = (
        "# Reproduction of the paper's experiments\n\n"
        "20 trials per training set, population 50, 100 generations, fast evaluator; made by "
        "`scripts/reproduce.py`. GN: first generation (0 = the random population) whose best "
        "f exceeds 2, over the successful trials.\n\n" + table(args.out) + "\n"
    )
    (ROOT / "docs" / "reproduction.md").write_text(text)
    readme = ROOT / "README.md"
    start, end = "<!-- reproduction:start -->", "<!-- reproduction:end -->"
    head, rest = readme.read_text().split(start, 1)
    readme.write_text(f"{head}{start}\n{table(args.out)}\n{end}{rest.split(end, 1)[1]}")
    print(text)


if __name__ == "__main__":
    main()
