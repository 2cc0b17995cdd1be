"""`groundstation tune --design`: eq. (8)'s PD chosen for a phase margin and crossover.

On eq. (1) the paper's target lands near the paper's C_x = 0.45 (1.64 s + 1); the designed
loop meets its targets when measured independently; --out is a config that flies; targets
no PD can meet, and design options without --design, are one-line errors.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from groundstation.cli import main
from groundstation.config import read_config
from groundstation.control.frequency_sweep import margins_from_response, sweep_grid
from groundstation.control.params import PAPER_PD_X, control_params_from, plant_params_from
from groundstation.control.plant import AxisPlant, PlantParams, position_plant
from groundstation.control.sampled_loop import sampled_loop_response
from groundstation.control.tuning import design_pd
from tests.identification.emulator_experiment import fly_experiment
from tests.support.paths import CONFIGS

LOOP_S = 1.0 / 15.0


def _design(capsys: pytest.CaptureFixture[str], *options: str) -> dict[str, dict[str, float]]:
    assert main(["tune", "--design", "--json", *options]) == 0
    result: dict[str, dict[str, float]] = json.loads(capsys.readouterr().out)
    return result


def test_the_papers_target_lands_near_the_papers_controller(
        capsys: pytest.CaptureFixture[str]) -> None:
    # On the sampled loop eq. (8) flies PM 50.4 deg at 4.97 rad/s; the round target 50 deg at
    # 5 rad/s gives K 0.460 (+2.2 %) and T_d 1.615 s (-1.5 %).
    got = _design(capsys)
    for axis in ("x", "y"):
        assert got[axis]["designed"] is True
        assert got[axis]["gain"] == pytest.approx(0.45, rel=0.03)
        assert got[axis]["derivative_time_s"] == pytest.approx(1.64, rel=0.02)
    assert got["altitude"]["designed"] is False and got["altitude"]["gain"] == 4.0
    # In FRTool's view (no hold, no filter) eq. (8) has PM 64.8 deg at 5.06 rad/s; 65 deg at
    # 5 rad/s there gives K 0.457 (+1.5 %), T_d 1.597 s (-2.6 %).
    frtool = _design(capsys, "--view", "continuous", "--phase-margin-deg", "65")
    assert frtool["x"]["gain"] == pytest.approx(0.45, rel=0.03)
    assert frtool["x"]["derivative_time_s"] == pytest.approx(1.64, rel=0.03)


def test_the_exact_figures_give_back_eq8() -> None:
    """The design inverts the analysis: eq. (8)'s own sampled figures give eq. (8) back."""
    x = position_plant(PlantParams().x)
    design = design_pd(x, PAPER_PD_X, 50.425730, 4.966052, LOOP_S, "sampled")
    assert design.gains.gain == pytest.approx(0.45, rel=1e-4)
    assert design.gains.derivative_time_s == pytest.approx(1.64, rel=1e-4)


@pytest.mark.parametrize(("plant", "margin", "crossover", "latency_s"), [
    (AxisPlant(3.5, 0.6, 0.18, False), 50.0, 3.0, 0.0),
    (AxisPlant(14.0, 1.5, 0.255, False), 50.0, 2.0, 0.0),
    (AxisPlant(7.27, 1.05, 0.1, False), 45.0, 4.0, 0.05),
])
def test_the_designed_sampled_loop_meets_its_targets(
        plant: AxisPlant, margin: float, crossover: float, latency_s: float) -> None:
    """Measured on a sweep of its own, the loop as built crosses over where asked with the
    margin asked."""
    regulated = position_plant(AxisPlant(plant.gain, plant.time_constant_s,
                                         plant.delay_s + latency_s, False))
    gains = design_pd(regulated, PAPER_PD_X, margin, crossover, LOOP_S, "sampled").gains
    omega = sweep_grid(0.01, 0.999 * math.pi / LOOP_S, 20001)
    measured = margins_from_response(omega, sampled_loop_response(regulated, gains, LOOP_S,
                                                                  omega))
    assert measured.phase_margin_deg == pytest.approx(margin, abs=0.05)
    assert measured.crossover_rad_s == pytest.approx(crossover, rel=1e-3)
    assert measured.gain_margin_db > 6.0


def test_out_is_a_config_with_the_design_and_its_plant(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    plant = tmp_path / "plant.toml"
    plant.write_text("[plant.x]\ngain = 3.5\ntime_constant_s = 0.6\ndelay_s = 0.18\n")
    out = tmp_path / "control.toml"
    got = _design(capsys, "--config", str(plant), "--axis", "x", "--crossover-rad-s", "3",
                  "--latency-ms", "20", "--out", str(out))
    doc = read_config(out)
    control, designed_for = control_params_from(doc, str(out)), plant_params_from(doc, str(out))
    assert control.pd_x.gain == pytest.approx(got["x"]["gain"], rel=1e-5)
    assert control.pd_x.derivative_time_s == pytest.approx(got["x"]["derivative_time_s"],
                                                           rel=1e-5)
    assert control.pd_y == PAPER_PD_X  # not designed: not written, the default stays
    assert designed_for.x == AxisPlant(3.5, 0.6, 0.18, False)  # without the latency
    assert designed_for.y == PlantParams().y
    # `tune --config` on the file, with the same latency, shows the design's loop.
    assert main(["tune", "--json", "--config", str(out), "--latency-ms", "20"]) == 0
    again = json.loads(capsys.readouterr().out)
    assert again["x"]["crossover_rad_s"] == pytest.approx(got["x"]["crossover_rad_s"])


def test_the_table_says_how_close_to_the_configured_gains(
        capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["tune", "--design", "--axis", "x"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].startswith("design: PM 50 deg at 5 rad/s on the sampled loop")
    assert "0.45 (1.64 s + 1): K +2.2 %, T_d -1.5 %" in lines[2]
    assert lines[3].startswith("loop 15 Hz")  # then the tune table of the designed loops


@pytest.mark.parametrize(("argv", "says"), [
    (["--design", "--phase-margin-deg", "80", "--crossover-rad-s", "5"],
     "--design, axis x: phase margin 80 deg at 5 rad/s: a PD K (T_d s + 1) reaches at most"),
    (["--design", "--crossover-rad-s", "30"], "above half the Nyquist frequency"),
    (["--phase-margin-deg", "50"], "--phase-margin-deg: only with --design"),
    (["--out", "x.toml"], "--out: only with --design"),
])
def test_errors_are_one_line(argv: list[str], says: str,
                             capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["tune", *argv]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and says in err[0], err



GAIN_14 = "gain = 14.0\ntime_constant_s = 1.5\ndelay_s = 0.255\n"


def _fly(tmp_path: Path, scenario: Path, config: Path, name: str,
         capsys: pytest.CaptureFixture[str]) -> dict[str, object]:
    assert main(["fly", "--fast", "--no-zenoh", "--json", "--scenario", str(scenario),
                 "--config", str(config), "--out", str(tmp_path / name)]) == 0
    summary: dict[str, object] = json.loads(capsys.readouterr().out)
    return summary


@pytest.mark.realtime  # an experiment, two fits, a design and two flights: about a minute
def test_identify_then_design_flies_the_gain_14_drone(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """Issue 15's drone that breaches the geofence with eq. (8): experiment, identify,
    tune --design, fly; the same flight with eq. (8) on the identified plant fails."""
    true = AxisPlant(14.0, 1.5, 0.255, False)
    log = tmp_path / "experiment.jsonl"
    fly_experiment(log, PlantParams(x=true, y=true), axes=("x", "y"))
    plant, control = tmp_path / "plant.toml", tmp_path / "control.toml"
    assert main(["identify", str(log), "--out", str(plant)]) == 0
    assert main(["tune", "--design", "--config", str(plant), "--crossover-rad-s", "2",
                 "--out", str(control)]) == 0
    capsys.readouterr()
    scenario = tmp_path / "fig14_gain14.toml"
    scenario.write_text((CONFIGS / "fig14_room.toml").read_text()
                        + f"\n[sim.plant.x]\n{GAIN_14}[sim.plant.y]\n{GAIN_14}")
    untuned = _fly(tmp_path, scenario, plant, "untuned", capsys)
    designed = _fly(tmp_path, scenario, control, "designed", capsys)
    assert untuned["outcome"] != "reached"
    assert designed["outcome"] == "reached" and designed["collisions"] == 0
    assert designed["true_path_error_rms_m"] <= 0.05  # type: ignore[operator]
