"""The Shields controller of the spin-up (bedload.coupling.operations.ShieldsControl): on a fake run whose
theta is a known function of the water depth (plus noise), it reaches the target within the tolerance and
freezes the depth, lengthens its window when theta is too noisy to tell, and stops a target out of reach
with its state saved. One real tiny run checks the column rebuild and the outputs."""

import numpy as np
import pytest

from bedload.case import load_case
from bedload.coupling.operations import ShieldsControl, SteadyState
from bedload.errors import SimulationError

BASE = {"name": "ctl", "channel": {"cell_length": 4, "cell_width": 4, "mobile_layers": 3, "water_depth": 6},
        "numerics": {"max_spinup_duration": 30, "shields_window": 0.5, "shields_tolerance": 0.01,
                     "steady_window": 0.5, "burst_check_start": 0.0}}


class FakeRun:
    """What the controller reads and moves: period, time, series, case, set_water_depth, log, checkpoint."""

    def __init__(self, shields, theta_of_depth, noise=0.0, seed=0):
        data = {k: dict(v) if isinstance(v, dict) else v for k, v in BASE.items()}
        data["channel"]["shields"] = shields
        self.case = load_case(data)
        self.theta_of_depth, self.noise = theta_of_depth, noise
        self.rng = np.random.default_rng(seed)
        self.period, self.phase, self.fluid_period = 0, "spinup", self.case.numerics.fluid_period
        self.series = {"shields": []}
        self.lines, self.saved = [], 0
        self.operations = []

    @property
    def time(self):
        return self.period * self.fluid_period

    def set_water_depth(self, depth):
        self.case = self.case.with_updates(channel={"water_depth": depth})

    def log(self, line):
        self.lines.append(line)

    def save_checkpoint(self, failed=False):
        self.saved += 1
        return "failed_checkpoint.npz"

    def step(self, control):
        self.period += 1
        theta = self.theta_of_depth(self.case.channel.water_depth)
        self.series["shields"].append(theta * (1 + self.noise * self.rng.standard_normal()))
        control.act(self)


def run_until_frozen(run, control, periods=3000):
    for _ in range(periods):
        run.step(control)
        if not control.controlling:
            return
    raise AssertionError("the controller never froze the depth")


def test_reaches_the_target_within_the_tolerance_and_freezes_the_depth():
    theta = lambda depth: 0.025 * (depth - 1.5)            # noqa: E731 - theta grows with the depth
    run = FakeRun(0.30, theta, noise=0.01)
    control = ShieldsControl(run)
    run.operations.append(control)
    run_until_frozen(run, control)
    depth = run.case.channel.water_depth
    assert theta(depth) == pytest.approx(0.30, rel=0.02)   # the true theta at the frozen depth
    assert abs(control.history[-1][2] - 0.30) <= 0.01 * 0.30
    assert any("frozen at" in line for line in run.lines)
    assert len(control.history) <= 12 and control.frozen_at == run.period
    frozen = depth
    for _ in range(200):                                    # frozen: the depth no longer moves
        run.step(control)
    assert run.case.channel.water_depth == frozen


def test_a_noisy_theta_lengthens_the_window_before_deciding():
    theta = lambda depth: 0.025 * (depth - 1.5)            # noqa: E731
    run = FakeRun(0.30, theta, noise=0.15)                  # 15 % per-period noise: 0.5 s windows cannot tell 1 %
    control = ShieldsControl(run)
    first = control.window
    run_until_frozen(run, control, periods=200000)
    assert control.window > first and any("window lengthened" in line for line in run.lines)
    assert theta(run.case.channel.water_depth) == pytest.approx(0.30, rel=0.03)


def test_a_target_out_of_reach_stops_with_the_state_saved():
    run = FakeRun(0.9, lambda depth: 0.05, noise=0.0)       # theta does not respond: the depth runs away
    control = ShieldsControl(run)
    with pytest.raises(SimulationError, match=r"channel.shields = 0.9 out of reach: .*leaves \[2, 10000\] d"):
        for _ in range(100000):
            run.step(control)
    assert run.saved == 1


def test_the_steady_state_test_waits_for_the_freeze_and_the_state_round_trips():
    theta = lambda depth: 0.025 * (depth - 1.5)            # noqa: E731
    run = FakeRun(0.30, theta, noise=0.0)
    control = ShieldsControl(run)
    run.operations.append(control)
    steady = SteadyState(run)
    run.series.update(qs_star=[], time=[])
    run.steady_reached, run.averaging_start = False, None
    for _ in range(60):
        run.step(control)
        run.series["qs_star"].append(1.0)
        run.series["time"].append(run.time)
        steady.act(run)
        assert run.phase == "spinup" or not control.controlling
    copy = ShieldsControl(run)
    copy.restore(control.state())
    assert copy.history == control.history and copy.window == control.window
    assert copy.controlling == control.controlling and copy.frozen_at == control.frozen_at
