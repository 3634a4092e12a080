"""`reproduce camera-course`: the per-bin camera and return table of docs/moser.md, checked by hand."""
from __future__ import annotations

import csv
from pathlib import Path

import pytest

from reproduce.analyses.camera_course import course, main, markdown


def _write(path: Path, header: list[str], rows: list[list]) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(header)
        w.writerows(rows)


def _run(root: Path, method: str = "moser", sensory: bool = True) -> Path:
    run = root / method / "walker_walk" / "small" / "default" / "seed0"
    header = ["step", "return", "camera_d", "camera_az", "camera_el", "sensor_out_of_bounds", "sensor_reward"]
    # bin (0, 10k]: steps 5k and 10k (the row AT 10k belongs to the first bin); bin (10k, 20k]: 15k, 20k;
    # bin (20k, 30k]: 25k only
    rows = [[5000, 1, 3.0, 90, -45, 0.0, -1.0], [10000, 1, 2.0, 80, -40, 0.5, -0.5], [15000, 1, 1.5, 90, -45, 0.25, 0.2],
            [20000, 1, 1.0, 90, -45, 0.75, 0.4], [25000, 1, 4.0, 100, -50, 1.0, -2.0]]
    if not sensory:
        rows = [r[:5] + ["", ""] for r in rows]
    _write(run / "train.csv", header, rows)
    _write(run / "eval.csv", ["step", "return"], [[0, 10], [10000, 20], [20000, 40], [30000, 80]])
    (run / "config.json").write_text("{}")
    return run


def test_bins_means_and_returns_by_hand(tmp_path: Path):
    c = course(_run(tmp_path), width=10_000, late=20_000)
    assert [b.end for b in c.bins] == [10_000, 20_000, 30_000]
    assert c.bins[0].camera == pytest.approx((2.5, 85.0, -42.5))
    assert c.bins[1].camera[0] == pytest.approx(1.25)
    assert c.bins[2].camera[0] == pytest.approx(4.0)
    assert [b.out_of_box for b in c.bins] == pytest.approx([0.25, 0.5, 1.0])
    assert [b.sensor_reward for b in c.bins] == pytest.approx([-0.75, 0.3, -2.0])
    assert [b.eval_return for b in c.bins] == [20, 40, 80]
    assert (c.final_step, c.final_return) == (30_000, 80)
    assert c.late_mean == pytest.approx((40 + 80) / 2)  # evaluations at 20k and 30k
    assert c.name == "moser walker_walk default seed 0"
    table = markdown([c], 20_000)
    assert ("| moser walker_walk default seed 0 | 2.50, 1.25, 4.00 | 25%, 50%, 100% | -0.75, 0.30, -2.00 | 20, 40, 80 "
            "| 80.0 (30k) | 60.0 |") in table


def test_late_mean_waits_for_the_run_to_get_there(tmp_path: Path):
    assert course(_run(tmp_path), late=60_000).late_mean is None


def test_a_fixed_camera_run_shows_no_box_share(tmp_path: Path):
    c = course(_run(tmp_path, "dreamerv2", sensory=False))
    assert all(b.out_of_box is None and b.sensor_reward is None for b in c.bins)
    assert "-, -, -" in markdown([c], 60_000)


def test_not_a_run_is_one_line(tmp_path: Path, capsys):
    assert main([str(tmp_path / "nothing")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "not a run directory" in err[0]


def test_csv_rows(tmp_path: Path):
    out = tmp_path / "course.csv"
    assert main([str(_run(tmp_path)), "--csv", str(out)]) == 0
    rows = list(csv.DictReader(open(out)))
    assert [r["bin_end"] for r in rows] == ["10000", "20000", "30000"]
    assert rows[0]["method"] == "moser" and rows[0]["seed"] == "0" and float(rows[1]["out_of_box"]) == 0.5
    assert float(rows[1]["sensor_reward"]) == pytest.approx(0.3)
