"""The drone's controller and the wind model against physical oracles."""

from __future__ import annotations

import math

import numpy as np
import pytest

from wtkit.sim.bullet import import_pybullet
from wtkit.sim.drone import GRAVITY, Drone, DroneConfig, Wind, WindConfig, configure_physics

p = import_pybullet()


@pytest.fixture()
def client():
    cid = p.connect(p.DIRECT)
    configure_physics(cid, DroneConfig())
    yield cid
    p.disconnect(cid)


def _still_wind(**kw) -> Wind:
    return Wind(WindConfig(mean_speed_mps=(0.0, 0.0), gust_sigma_mps=0.0, **kw), np.random.default_rng(0))


def test_hover_thrust_is_the_weight(client, monkeypatch):
    cfg = DroneConfig()
    drone = Drone(client, cfg, (0.0, 0.0, 50.0), 0.0, _still_wind())
    forces = []
    real = p.applyExternalForce

    def spy(body, link, force, pos, frame, physicsClientId):
        forces.append(force)
        return real(body, link, force, pos, frame, physicsClientId=physicsClientId)

    monkeypatch.setattr(p, "applyExternalForce", spy)
    drone.fly(2.0)
    f = np.asarray(forces)
    assert len(f) == 2 * cfg.control_hz
    np.testing.assert_allclose(f[:, 2], cfg.mass_kg * GRAVITY, rtol=1e-6)  # hover: thrust = m g
    np.testing.assert_allclose(f[:, :2], 0.0, atol=1e-9)
    kin = drone.kinematics()
    assert abs(kin.position[2] - 50.0) < 1e-3 and np.abs(kin.velocity).max() < 1e-3


def test_a_set_point_step_settles_within_the_action_time_and_keeps_the_speed_limit(client):
    cfg = DroneConfig()
    drone = Drone(client, cfg, (0.0, 0.0, 50.0), 0.0, _still_wind())
    drone.move_body(8.0, 0.0, 0.0, 0.0, 5.0)  # one 8 m forward action
    speeds, xs = [], []
    for _ in range(4 * cfg.control_hz):  # 4 s in control ticks
        drone.fly(1.0 / cfg.control_hz)
        kin = drone.kinematics()
        speeds.append(math.hypot(*kin.velocity[:2]))
        xs.append(kin.position[0])
    assert max(speeds) <= cfg.max_speed_mps * 1.02  # the speed limit holds
    t90 = next(i for i, x in enumerate(xs) if x >= 0.9 * 8.0) / cfg.control_hz
    assert t90 <= 2.0  # 90 % of the step within one action (2 s)
    assert abs(xs[-1] - 8.0) < 0.2 and max(xs) < 8.0 * 1.1  # settled, overshoot below 10 %


def test_a_steady_wind_is_rejected_by_the_integral_action(client):
    cfg = DroneConfig()
    wind = Wind(WindConfig(mean_speed_mps=(3.0, 3.0), gust_sigma_mps=0.0), np.random.default_rng(1))
    drone = Drone(client, cfg, (0.0, 0.0, 50.0), 0.0, wind)
    drone.fly(15.0)
    pos = np.asarray(drone.kinematics().position)
    assert np.linalg.norm(pos - (0.0, 0.0, 50.0)) < 0.15
    assert np.linalg.norm(wind.mean) == pytest.approx(3.0)


def test_gusts_have_the_ornstein_uhlenbeck_sigma_and_correlation_time():
    sigma, tau, dt, n = 1.5, 2.0, 0.1, 200_000
    wind = Wind(WindConfig(mean_speed_mps=(0.0, 0.0), gust_sigma_mps=sigma, gust_tau_s=tau), np.random.default_rng(7))
    g = np.array([wind.step(dt) for _ in range(n)])
    assert np.allclose(g.std(axis=0), sigma, rtol=0.05)  # stationary standard deviation = sigma
    lag = int(round(tau / dt))
    x = g[:, 0] - g[:, 0].mean()
    rho = float(np.dot(x[:-lag], x[lag:]) / np.dot(x, x))
    assert rho == pytest.approx(math.exp(-1.0), abs=0.05)  # correlation exp(-t / tau) at t = tau
