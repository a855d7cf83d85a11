"""experiments/papers_report.py: its kinematics against the jumper FMU's own outputs, its
range arithmetic against hand-worked cases, and its rule that a difference over 10 %
needs a reason (a report with one missing stops and names it)."""

import math
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

from conftest import cosim_binary, reader_folder

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "experiments"))
import papers_report  # noqa: E402
from cosim_results import read_results  # noqa: E402


def test_range_arithmetic():
    assert papers_report.range_difference(20.0, 18.0, 27.0) == 0.0
    assert papers_report.range_difference(9.0, 18.0, 27.0) == pytest.approx(-0.5)
    assert papers_report.range_difference(54.0, 18.0, 27.0) == pytest.approx(1.0)
    assert papers_report.range_gap((0.1, 0.2), (0.15, 0.3)) == 0.0
    assert papers_report.range_gap((0.03, 0.06), (0.12, 0.17)) == pytest.approx(-0.5)
    assert papers_report.range_gap((0.4, 0.5), (0.1, 0.2)) == pytest.approx(1.0)


def test_leg_points_by_hand():
    # Straight leg, all segments down: the tip 0.16 m below the hip.
    pts = papers_report.leg_points(0.2, 0.0, 0.0, 0.0)
    assert [(round(float(x), 12), round(float(z), 12)) for x, z in pts] == [
        (0.0, 0.2), (0.0, 0.14), (0.0, 0.08), (0.0, 0.04)]
    # Hip folded 90 deg: the thigh points forward; knee folded back 90 deg: the shank down.
    pts = papers_report.leg_points(0.0, math.pi / 2, math.pi / 2, 0.0)
    assert pts[1][0] == pytest.approx(0.06) and pts[1][1] == pytest.approx(0.0, abs=1e-15)
    assert pts[2][0] == pytest.approx(0.06) and pts[2][1] == pytest.approx(-0.06)


def test_the_stick_figure_meets_the_jumpers_own_tip(tmp_path):
    """The report's kinematics, written from the model's description, put the foot tip
    where the jumper FMU says it is, over a whole jump of the paper's protocol."""
    folder = reader_folder(tmp_path / "reader")
    out = folder / "results" / "jump_paper.csv"
    subprocess.run([str(cosim_binary()), "run", "-q", str(folder / "experiments" / "jump_paper.toml"),
                    "-o", str(out)], check=True)
    c, _ = read_results(out)
    pts = papers_report.leg_points(c["jumper.body.height"], c["jumper.hip.angle"], c["jumper.knee.angle"],
                                   c["jumper.ankle.angle"])
    tip_x, tip_z = pts[-1]
    assert abs(tip_x - c["jumper.tip.x"]).max() < 1e-12
    assert abs(tip_z - c["jumper.tip.z"]).max() < 1e-12
    # The foot's direction is phi3 = q_hip - q_knee + q_ankle.
    phi3 = c["jumper.hip.angle"] - c["jumper.knee.angle"] + c["jumper.ankle.angle"]
    assert abs(phi3 - c["jumper.tip.pitch"]).max() < 1e-12
    # It jumped: the centre of mass ends well above its start.
    assert c["jumper.com.z"][-1] > c["jumper.com.z"][0] + 0.05


def test_a_difference_without_a_reason_is_named():
    papers = tomllib.loads((ROOT / "experiments" / "papers.toml").read_text())
    report = papers_report.Report(papers)
    assert report.reason("jump", "peak_ground_force.jump", -0.05) == ""
    assert report.reason("jump", "peak_ground_force.jump", -0.3) == papers["jump"]["reasons"]["peak_ground_force.jump"]
    assert report.missing == []
    assert report.reason("jump", "peak_ground_force.nowhere", 0.25) == "(no reason given)"
    assert report.missing == ['[jump.reasons] "peak_ground_force.nowhere" (+25%)']
    # A substrate where no trial took off has nothing to compare: it needs a reason too.
    assert papers_report.range_difference(math.nan, 18.0, 27.0) != papers_report.range_difference(math.nan, 18.0, 27.0)
    assert report.reason("jump", "peak_ground_force.none", math.nan) == "(no reason given)"
    assert report.missing[-1] == '[jump.reasons] "peak_ground_force.none" (no trial took off)'



def test_the_swim_report_takes_the_published_values_from_papers_toml():
    import swim_report

    papers = tomllib.loads((ROOT / "experiments" / "papers.toml").read_text())["swim"]
    assert swim_report.PAPER["muscle_impulse_N_s"] == tuple(papers["muscle_impulse_N_s"])
    assert swim_report.PAPER["thrust_impulse_N_s"] == pytest.approx(
        tuple(x * 1e-3 for x in papers["thrust_impulse_mN_s"]))
    assert swim_report.PAPER["peak_velocity_m_s"] == tuple(papers["peak_speed_m_s"])
