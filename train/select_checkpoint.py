#!/usr/bin/env python3
"""Chooses a run's checkpoint by validation in generated worlds instead of taking the last one.

PPO's last checkpoint is not its best: at the final action std the policy drifts from one
hundred episodes to the next (train/models/README.md), and the training goal rate is measured
with exploration noise on worlds of varying difficulty. This exports every kept checkpoint
(`checkpoint-epNNNNN.pt`) of the given runs to ONNX, runs the evaluation protocol
(`swan-eval`, the very closed loop of the nodes) on validation worlds, and ranks them.

Validation worlds are `procgen:SEED` for small seeds (the family drawn from the seed like the
training distribution); training episodes draw their worlds from seeds far above them, and
the test scenes' layouts are not generated at all, so neither training nor testing data is
used to choose. `ST(all=1)`, the planner's default weights, runs on the same worlds as a
reference.

Rank: complete runs minus collided runs (a run that collided counts against a checkpoint
whether or not it then reached the goal), then fewer active collisions, then later episode.

  tools/train.sh --select train/runs/pg5 --from 800 --worlds 60
writes OUT (default RUN/selection) with `selection.csv`, `selection.md`, the ONNX files and
the evaluation's results, and prints the ranking.
"""

from __future__ import annotations

import argparse
import csv
import os
import re
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
REFERENCE = "ST(all=1)"
CHECKPOINT = re.compile(r"checkpoint-ep(\d+)\.pt$")


@dataclass
class Score:
    method: str
    runs: int = 0
    complete: int = 0
    collided: int = 0
    active_collisions: int = 0
    time_sum_s: float = 0.0

    @property
    def rank_key(self):
        return (self.complete - self.collided, -self.active_collisions)

    @property
    def mean_time_s(self) -> float:
        return self.time_sum_s / self.complete if self.complete else float("nan")


def validation_scenes(worlds: int, first_seed: int = 1) -> list[str]:
    if worlds < 1:
        raise ValueError("--worlds must be at least 1")
    if first_seed < 0:
        raise ValueError("--first-world must not be negative")
    return [f"procgen:{s}" for s in range(first_seed, first_seed + worlds)]


def checkpoints(run: Path, first_episode: int, every: int) -> list[tuple[int, Path]]:
    """The run's kept checkpoints from `first_episode` on, every `every`-th episode count."""
    found = []
    for p in sorted(run.glob("checkpoint-ep*.pt")):
        m = CHECKPOINT.search(p.name)
        if m and int(m.group(1)) >= first_episode and int(m.group(1)) % every == 0:
            found.append((int(m.group(1)), p))
    return found


def summarise(rows) -> dict[str, Score]:
    """Per-method totals from swan-eval's runs.csv rows (dicts)."""
    scores: dict[str, Score] = {}
    for r in rows:
        s = scores.setdefault(r["method"], Score(r["method"]))
        s.runs += 1
        if r["complete"] == "true":
            s.complete += 1
            s.time_sum_s += float(r["time_s"])
        s.collided += r["collided"] == "true"
        s.active_collisions += int(r["active_collisions"])
    return scores


def ranked(scores: dict[str, Score]) -> list[Score]:
    """Candidates best first (the reference left out); ties go to the later checkpoint."""
    cands = [s for m, s in scores.items() if m != REFERENCE]
    return sorted(cands, key=lambda s: (s.rank_key, s.method), reverse=True)


def in_order(scores: dict[str, Score]) -> list[Score]:
    """The reference first, then the candidates best first: the order of every output."""
    return ([scores[REFERENCE]] if REFERENCE in scores else []) + ranked(scores)


def table(scores: dict[str, Score]) -> str:
    lines = ["| method | complete | collided runs | active collisions | mean time (complete) |",
             "|---|---|---|---|---|"]
    for s in in_order(scores):
        lines.append(f"| {s.method} | {s.complete} / {s.runs} | {s.collided} | "
                     f"{s.active_collisions} | {s.mean_time_s:.1f} s |")
    return "\n".join(lines) + "\n"


def swan_eval_binary() -> Path:
    exe = Path(os.environ.get("SWAN_EVAL", ""))
    if exe.is_file():
        return exe
    target = Path(os.environ.get("CARGO_TARGET_DIR", ROOT / "target"))
    subprocess.run(["cargo", "build", "--release", "-q", "-p", "swan", "--bin", "swan-eval"],
                   cwd=ROOT, check=True)
    return target / "release" / "swan-eval"


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("runs", type=Path, nargs="+",
                   help="run directories (train/runs/NAME), or single checkpoint-epNNNNN.pt files")
    p.add_argument("--from", dest="first", type=int, default=0, help="first episode count considered")
    p.add_argument("--every", type=int, default=100, help="take checkpoints whose episode count is a multiple of this")
    p.add_argument("--worlds", type=int, default=60, help="validation worlds procgen:F..F+N-1")
    p.add_argument("--first-world", type=int, default=1,
                   help="F: a second look at close candidates takes further worlds")
    p.add_argument("--runs-per-world", type=int, default=1)
    p.add_argument("--threads", type=int, default=0, help="swan-eval threads (0: all cores)")
    p.add_argument("--out", type=Path, help="output directory (default FIRST_RUN/selection)")
    args = p.parse_args(argv)
    if args.every < 1:
        p.error("--every must be at least 1")

    try:
        scenes = validation_scenes(args.worlds, args.first_world)  # before any work
    except ValueError as e:
        p.error(str(e))
    found = []  # (run name, episode, checkpoint), all checked before anything is written
    for run in args.runs:
        m = CHECKPOINT.search(run.name)
        if run.is_file() and m:
            found.append((run.parent.name, int(m.group(1)), run))
        elif run.is_dir():
            kept = checkpoints(run, args.first, args.every)
            if not kept:
                sys.exit(f"{run}: no checkpoint-epNNNNN.pt from episode {args.first} on")
            found += [(run.name, episode, ck) for episode, ck in kept]
        else:
            sys.exit(f"{run}: neither a run directory nor a checkpoint-epNNNNN.pt file")
    out = args.out or (args.runs[0] if args.runs[0].is_dir() else args.runs[0].parent) / "selection"
    (out / "onnx").mkdir(parents=True, exist_ok=True)
    models = []
    for name, episode, ck in found:
        onnx = out / "onnx" / f"{name}-ep{episode:05d}.onnx"
        # Re-exported when the checkpoint is newer (a run trained again into the same dir).
        if not onnx.exists() or onnx.stat().st_mtime < ck.stat().st_mtime:
            from export import main as export  # torch only where it is needed

            export([str(ck), "--out", str(onnx), "--reference-count", "2"])
        models.append(onnx)

    cmd = [str(swan_eval_binary()), "--scenes", ",".join(scenes), "--runs", str(args.runs_per_world),
           "--methods", ",".join([REFERENCE] + [f"onnx:{m}" for m in models]),
           "--no-plots", "--no-progress", "--out", str(out / "eval")]
    if args.threads:
        cmd += ["--threads", str(args.threads)]
    print(" ".join(cmd), flush=True)
    if subprocess.run(cmd).returncode != 0:
        sys.exit("swan-eval failed (its message is above); nothing was ranked")
    with open(out / "eval" / "runs.csv", newline="") as f:
        scores = summarise(csv.DictReader(f))

    best = ranked(scores)[0]
    with open(out / "selection.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["method", "runs", "complete", "collided", "active_collisions", "mean_time_s"])
        for s in in_order(scores):
            w.writerow([s.method, s.runs, s.complete, s.collided, s.active_collisions, f"{s.mean_time_s:.2f}"])
    md = (f"Validation: {len(scenes)} generated worlds ({scenes[0]}..{scenes[-1].split(':')[1]}), "
          f"{args.runs_per_world} run(s) each, ground truth, 60 s limit.\n\n" + table(scores) +
          f"\nBest: {best.method}\n")
    (out / "selection.md").write_text(md)
    print(md)


if __name__ == "__main__":
    main()
