"""Tests of bench/run.py's regression check, on the committed bench/results.md and doctored
copies of it (no benchmark is run): `bench/peer/.venv/bin/python -m unittest bench/test_run.py`
(run.py imports the numpy peer; bench/peer/setup.sh makes that environment)."""

from __future__ import annotations

import sys
import unittest
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import run  # noqa: E402

RESULTS = (Path(__file__).resolve().parent / "results.md").read_text()


def doctored(text: str, first_cell: str, old: str, new: str) -> str:
    """`text` with `old` replaced by `new` in the first table row whose first cell is
    `first_cell` and which holds `old`."""
    lines = text.splitlines()
    for i, line in enumerate(lines):
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if line.startswith("|") and cells[0] == first_cell and old in line:
            lines[i] = line.replace(old, new, 1)
            return "\n".join(lines) + "\n"
    raise AssertionError(f"no row {first_cell!r} holding {old!r}")


def speedup_of(text: str, first_cell: str) -> str:
    """The 'numpy / gelcollapse' cell of row `first_cell` of section 1."""
    key = next(k for k in run.ratio_cells(text) if k[1] == first_cell and k[2] == run.SPEEDUPS[0])
    header, row = None, None
    for line in text.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if line.startswith("|") and run.SPEEDUPS[0] in cells:
            header = cells
        elif header and line.startswith("|") and cells[0] == key[1]:
            row = cells
            break
    return row[header.index(run.SPEEDUPS[0])]


class Regressions(unittest.TestCase):
    def test_the_committed_results_are_read(self):
        cells = run.ratio_cells(RESULTS)
        self.assertTrue(any(k[2] == run.SPEEDUPS[0] for k in cells), cells)
        self.assertTrue(any(k[2] == run.SPEEDUPS[1] for k in cells), cells)
        self.assertTrue(any(k[2] == run.COSTS[0] for k in cells), cells)

    def test_no_change_reports_nothing(self):
        self.assertEqual(run.regressions(RESULTS, RESULTS), [])

    def test_a_speedup_that_halved_is_reported_beyond_its_spread(self):
        cell = speedup_of(RESULTS, "1000")
        med = float(cell.split("x")[0])
        slow = f"{med / 2:.3g}x [{med / 2.2:.3g}-{med / 1.8:.3g}]"
        new = doctored(RESULTS, "1000", cell, slow)
        lines = run.regressions(RESULTS, new)
        self.assertEqual(len(lines), 1, lines)
        self.assertIn("numpy / gelcollapse", lines[0])
        self.assertIn("beyond the spread", lines[0])
        # Better or 10 % worse: nothing.
        self.assertEqual(run.regressions(RESULTS, doctored(RESULTS, "1000", cell, f"{med * 2:.3g}x")), [])
        self.assertEqual(run.regressions(RESULTS, doctored(RESULTS, "1000", cell, f"{med * 0.9:.3g}x")), [])

    def test_a_drop_within_the_new_spread_says_so(self):
        cell = speedup_of(RESULTS, "1000")
        med = float(cell.split("x")[0])
        noisy = f"{med * 0.7:.3g}x [{med * 0.5:.3g}-{med:.3g}]"
        lines = run.regressions(RESULTS, doctored(RESULTS, "1000", cell, noisy))
        self.assertEqual(len(lines), 1, lines)
        self.assertIn("within the spread", lines[0])

    def test_a_cost_ratio_that_rose_is_reported(self):
        # explicit / IDA is a cost: a rise by 2x is a drop of the speed-up by half.
        key = next(k for k in run.ratio_cells(RESULTS) if k[2] == run.COSTS[0])
        section = RESULTS[RESULTS.index("## " + key[0]):]
        row = next(line for line in section.splitlines()
                   if line.startswith("|") and line.strip("| ").startswith(key[1] + " "))
        cell = [c.strip() for c in row.strip().strip("|").split("|")][-1]
        med = float(cell.split("x")[0])
        new = doctored(RESULTS, key[1], cell, f"{med * 2:.3g}x")
        lines = run.regressions(RESULTS, new)
        self.assertEqual(len(lines), 1, lines)
        self.assertIn("explicit / IDA", lines[0])


if __name__ == "__main__":
    unittest.main()
