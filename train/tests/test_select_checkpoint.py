"""select_checkpoint: which checkpoints it takes and how it ranks them (no torch needed)."""

import sys
import tempfile
import unittest
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
import select_checkpoint as sc  # noqa: E402


def row(method, complete, collided, active=0, time_s=20.0):
    return {"method": method, "complete": "true" if complete else "false",
            "collided": "true" if collided else "false", "active_collisions": str(active),
            "time_s": str(time_s)}


class SelectCheckpointTest(unittest.TestCase):
    def test_checkpoints_from_and_every(self):
        with tempfile.TemporaryDirectory() as d:
            run = Path(d)
            for ep in (100, 200, 300, 400):
                (run / f"checkpoint-ep{ep:05d}.pt").write_bytes(b"")
            (run / "checkpoint.pt").write_bytes(b"")  # the latest, not a kept one
            self.assertEqual([e for e, _ in sc.checkpoints(run, 200, 100)], [200, 300, 400])
            self.assertEqual([e for e, _ in sc.checkpoints(run, 0, 200)], [200, 400])
            self.assertEqual(sc.checkpoints(run, 500, 100), [])

    def test_ranking_counts_collided_runs_against_completion(self):
        rows = [row("ST(all=1)", True, False)] * 3
        rows += [row("policy(a-ep00100)", True, False)] * 2 + [row("policy(a-ep00100)", False, False)]
        # b completes all three but one of them collided: as good as a on the first key,
        # worse on active collisions.
        rows += [row("policy(a-ep00200)", True, False)] * 2 + [row("policy(a-ep00200)", True, True, 4)]
        rows += [row("policy(a-ep00300)", True, False, 0, 10.0)] * 3
        scores = sc.summarise(rows)
        self.assertEqual(scores["policy(a-ep00200)"].collided, 1)
        self.assertEqual(scores["policy(a-ep00200)"].active_collisions, 4)
        self.assertAlmostEqual(scores["policy(a-ep00300)"].mean_time_s, 10.0)
        order = [s.method for s in sc.ranked(scores)]
        self.assertEqual(order, ["policy(a-ep00300)", "policy(a-ep00100)", "policy(a-ep00200)"])
        self.assertNotIn("ST(all=1)", order)
        md = sc.table(scores)
        self.assertTrue(md.splitlines()[2].startswith("| ST(all=1) | 3 / 3 |"))

    def test_ties_go_to_the_later_checkpoint(self):
        rows = [row("policy(a-ep00100)", True, False), row("policy(a-ep00900)", True, False)]
        self.assertEqual(sc.ranked(sc.summarise(rows))[0].method, "policy(a-ep00900)")

    def test_validation_worlds(self):
        self.assertEqual(sc.validation_scenes(3), ["procgen:1", "procgen:2", "procgen:3"])
        self.assertEqual(sc.validation_scenes(2, 41), ["procgen:41", "procgen:42"])
        with self.assertRaises(ValueError):
            sc.validation_scenes(0)
        with self.assertRaises(ValueError):
            sc.validation_scenes(3, -1)


if __name__ == "__main__":
    unittest.main()
