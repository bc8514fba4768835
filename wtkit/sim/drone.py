"""A position-hold drone in pybullet: rigid body, set-point controller and wind.

The drone is one rigid body (a sphere of ``radius_m`` with mass ``mass_kg``) in the caller's
pybullet client. Rotor aerodynamics are not modelled: at ``control_hz`` a cascade controller
turns the position set-point into a velocity set-point (proportional, speed-limited), the
velocity error into an acceleration (PI, limited by the tilt cone ``g tan(max_tilt)``), and
applies the resulting thrust vector at the centre of mass; physics runs at ``physics_hz`` with
the force held over the sub-steps. Attitude follows the thrust direction and the yaw set-point
through PD torques, so roll and pitch are those a quadrotor would need for that acceleration.
Wind acts as linear drag on the air-relative velocity: ``F = drag_coeff (v_wind - v)``, with a
per-episode mean wind plus Ornstein-Uhlenbeck gusts (:class:`Wind`).

World frame: x, y horizontal, z up, metres; yaw counter-clockwise from +x. pybullet is loaded
when the first drone is built or the physics is configured, not on import.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from wtkit.config import check_range, check_value
from wtkit.errors import ConfigError
from wtkit.sim.bullet import import_pybullet

GRAVITY = 9.81


@dataclass(frozen=True)
class DroneConfig:
    """Rigid-body drone and its position set-point controller (units SI, world z up)."""

    mass_kg: float = 1.5
    radius_m: float = 0.5
    """Radius of the collision sphere (airframe plus propellers)."""
    physics_hz: int = 240
    """Physics rate (pybullet fixed time step = 1 / physics_hz)."""
    control_hz: int = 30
    """Controller rate; physics_hz must be a multiple (forces are held over the sub-steps)."""
    max_speed_mps: float = 6.0
    """Horizontal speed limit."""
    max_climb_mps: float = 3.0
    """Vertical speed limit."""
    max_tilt_deg: float = 30.0
    """Tilt limit: horizontal acceleration <= g tan(max_tilt)."""
    max_yaw_rate_dps: float = 45.0
    pos_gain: float = 1.5
    """Position error (m) to velocity set-point (m/s), 1/s."""
    vel_gain: float = 3.0
    """Velocity error to acceleration, 1/s."""
    vel_int_gain: float = 0.5
    """Integral of the velocity error to acceleration (rejects steady wind), 1/s^2."""
    yaw_gain: float = 3.0
    """Yaw error (rad) to yaw-rate set-point (rad/s), 1/s."""
    drag_coeff: float = 0.3
    """Linear aerodynamic drag, N per m/s of air-relative velocity (wind enters through it)."""

    def __post_init__(self) -> None:
        check_value("drone.mass_kg", self.mass_kg, 0.05)
        check_value("drone.radius_m", self.radius_m, 0.05)
        check_value("drone.control_hz", self.control_hz, 1)
        if self.physics_hz % self.control_hz:
            raise ConfigError(
                f"drone.physics_hz: {self.physics_hz} is not a multiple of drone.control_hz {self.control_hz}"
            )
        check_value("drone.max_tilt_deg", self.max_tilt_deg, 1.0, 60.0)


@dataclass(frozen=True)
class WindConfig:
    """Mean wind plus Ornstein-Uhlenbeck gusts, drawn per episode (world frame, m/s)."""

    mean_speed_mps: tuple[float, float] = (0.0, 3.0)
    """Range of the mean horizontal wind speed; the direction is uniform."""
    gust_sigma_mps: float = 1.0
    """Standard deviation of the gusts per axis (light turbulence); 0 switches gusts off."""
    gust_tau_s: float = 2.0
    """Correlation time of the gusts."""

    def __post_init__(self) -> None:
        check_range("wind.mean_speed_mps", self.mean_speed_mps, 0.0)
        check_value("wind.gust_sigma_mps", self.gust_sigma_mps, 0.0)
        check_value("wind.gust_tau_s", self.gust_tau_s, 0.01)


@dataclass(frozen=True)
class Kinematics:
    """The drone's own state estimate (world frame: x, y horizontal, z up; SI units).

    Attributes:
        position: (3,) metres.
        velocity: (3,) m/s.
        rpy: roll, pitch, yaw in radians (yaw counter-clockwise from the world x axis).
        yaw_rate: rad/s.
    """

    position: tuple[float, float, float]
    velocity: tuple[float, float, float]
    rpy: tuple[float, float, float]
    yaw_rate: float


def wrap_angle(a: float) -> float:
    """Angle wrapped to (-pi, pi]."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi


class Wind:
    """Mean wind plus Ornstein-Uhlenbeck gusts per axis, advanced with exact discretisation.

    Args:
        cfg: wind parameters.
        rng: the episode's generator (draws the mean wind now and the gusts as it is stepped).
    """

    def __init__(self, cfg: WindConfig, rng: np.random.Generator) -> None:
        speed = float(rng.uniform(*cfg.mean_speed_mps))
        heading = float(rng.uniform(0.0, 2.0 * math.pi))
        self.mean = np.array([speed * math.cos(heading), speed * math.sin(heading), 0.0])
        self.sigma = cfg.gust_sigma_mps
        self.tau = cfg.gust_tau_s
        self.rng = rng
        self.gust = rng.normal(0.0, self.sigma, 3) if self.sigma > 0 else np.zeros(3)

    def step(self, dt: float) -> np.ndarray:
        """Advance the gusts by ``dt`` seconds and return the wind velocity (3,) m/s."""
        if self.sigma > 0:
            a = math.exp(-dt / self.tau)
            self.gust = a * self.gust + self.sigma * math.sqrt(1.0 - a * a) * self.rng.normal(0.0, 1.0, 3)
        return self.mean + self.gust


class Drone:
    """The drone body and its controller in pybullet client ``client``.

    Args:
        client: pybullet physics client id (the simulator's).
        cfg: drone parameters.
        position: start position (3,) metres.
        yaw: start heading in radians.
        wind: the wind model, or None for still air.
    """

    def __init__(
        self,
        client: int,
        cfg: DroneConfig,
        position: tuple[float, float, float],
        yaw: float,
        wind: Wind | None = None,
    ) -> None:
        p = import_pybullet()
        self._p = p
        self.client = client
        self.cfg = cfg
        self.wind = wind
        shape = p.createCollisionShape(p.GEOM_SPHERE, radius=cfg.radius_m, physicsClientId=client)
        orn = p.getQuaternionFromEuler((0.0, 0.0, yaw))
        self.body = p.createMultiBody(
            baseMass=cfg.mass_kg,
            baseCollisionShapeIndex=shape,
            baseVisualShapeIndex=-1,
            basePosition=list(position),
            baseOrientation=orn,
            physicsClientId=client,
        )
        p.changeDynamics(self.body, -1, linearDamping=0.0, angularDamping=0.0, physicsClientId=client)
        self.inertia = 0.4 * cfg.mass_kg * cfg.radius_m**2
        self.setpoint = np.array(position, dtype=np.float64)
        self.yaw_setpoint = float(yaw)
        self.vel_int = np.zeros(3)
        self.time_s = 0.0

    # --- state -----------------------------------------------------------------------------
    def kinematics(self) -> Kinematics:
        """Position, velocity, attitude and yaw rate (the drone's GPS/IMU state)."""
        p = self._p
        pos, orn = p.getBasePositionAndOrientation(self.body, physicsClientId=self.client)
        vel, ang = p.getBaseVelocity(self.body, physicsClientId=self.client)
        rpy = p.getEulerFromQuaternion(orn)
        return Kinematics(tuple(pos), tuple(vel), tuple(rpy), float(ang[2]))

    # --- set-points --------------------------------------------------------------------------
    def move_body(self, forward: float, left: float, up: float, yaw_deg: float, min_altitude: float) -> None:
        """Shift the set-point by a body-frame offset (heading frame, metres) and turn it by ``yaw_deg``."""
        c, s = math.cos(self.yaw_setpoint), math.sin(self.yaw_setpoint)
        self.setpoint += (c * forward - s * left, s * forward + c * left, up)
        self.setpoint[2] = max(self.setpoint[2], min_altitude)
        self.yaw_setpoint = wrap_angle(self.yaw_setpoint + math.radians(yaw_deg))

    def move_world(self, dx: float, dy: float, dz: float, min_altitude: float) -> None:
        """Shift the set-point by a world-frame offset in metres."""
        self.setpoint += (dx, dy, dz)
        self.setpoint[2] = max(self.setpoint[2], min_altitude)

    # --- control + physics --------------------------------------------------------------------
    def _control(self, dt: float) -> None:
        cfg, p = self.cfg, self._p
        pos, orn = p.getBasePositionAndOrientation(self.body, physicsClientId=self.client)
        vel, ang = p.getBaseVelocity(self.body, physicsClientId=self.client)
        pos, vel, ang = np.asarray(pos), np.asarray(vel), np.asarray(ang)
        # position -> velocity set-point, speed limited
        v_sp = cfg.pos_gain * (self.setpoint - pos)
        h = math.hypot(v_sp[0], v_sp[1])
        if h > cfg.max_speed_mps:
            v_sp[:2] *= cfg.max_speed_mps / h
        v_sp[2] = min(max(v_sp[2], -cfg.max_climb_mps), cfg.max_climb_mps)
        # velocity PI -> acceleration, tilt limited
        err = v_sp - vel
        self.vel_int = np.clip(self.vel_int + err * dt, -3.0, 3.0)
        acc = cfg.vel_gain * err + cfg.vel_int_gain * self.vel_int
        a_max = GRAVITY * math.tan(math.radians(cfg.max_tilt_deg))
        ah = math.hypot(acc[0], acc[1])
        if ah > a_max:
            acc[:2] *= a_max / ah
        acc[2] = min(max(acc[2], -0.5 * GRAVITY), GRAVITY)
        thrust = cfg.mass_kg * (acc + (0.0, 0.0, GRAVITY))
        force = thrust.copy()
        if self.wind is not None:
            force += cfg.drag_coeff * (self.wind.step(dt) - vel)
        else:
            force -= cfg.drag_coeff * vel
        p.applyExternalForce(self.body, -1, force.tolist(), pos.tolist(), p.WORLD_FRAME, physicsClientId=self.client)
        # attitude: roll/pitch toward the thrust direction, yaw toward the set-point (PD torques)
        roll, pitch, yaw = p.getEulerFromQuaternion(orn)
        ax, ay = acc[0], acc[1]
        cy, sy = math.cos(yaw), math.sin(yaw)
        pitch_sp = math.atan2(cy * ax + sy * ay, GRAVITY + acc[2])
        roll_sp = -math.atan2(-sy * ax + cy * ay, GRAVITY + acc[2])
        yaw_err = wrap_angle(self.yaw_setpoint - yaw)
        rate_max = math.radians(cfg.max_yaw_rate_dps)
        yaw_rate_sp = min(max(cfg.yaw_gain * yaw_err, -rate_max), rate_max)
        wn = min(8.0, cfg.control_hz / 6.0)  # attitude bandwidth, rad/s (stable at the control rate)
        # roll/pitch act about the heading frame's x/y axes: rotate rates in and torques out
        w_roll = cy * ang[0] + sy * ang[1]
        w_pitch = -sy * ang[0] + cy * ang[1]
        t_roll = self.inertia * (wn * wn * (roll_sp - roll) - 2.0 * wn * w_roll)
        t_pitch = self.inertia * (wn * wn * (pitch_sp - pitch) - 2.0 * wn * w_pitch)
        t_yaw = self.inertia * 2.0 * wn * (yaw_rate_sp - ang[2])
        torque = (cy * t_roll - sy * t_pitch, sy * t_roll + cy * t_pitch, t_yaw)
        p.applyExternalTorque(self.body, -1, torque, p.WORLD_FRAME, physicsClientId=self.client)

    def fly(self, duration_s: float, contact_bodies: tuple[int, ...] = ()) -> bool:
        """Fly toward the set-point for ``duration_s`` seconds; True if the drone touched ``contact_bodies``.

        The physics engine must be set to ``fixedTimeStep = 1 / control_hz`` with
        ``numSubSteps = physics_hz / control_hz`` (see :func:`configure_physics`).
        """
        dt = 1.0 / self.cfg.control_hz
        ticks = max(1, int(round(duration_s * self.cfg.control_hz)))
        p = self._p
        for _ in range(ticks):
            self._control(dt)
            p.stepSimulation(physicsClientId=self.client)
            self.time_s += dt
            if contact_bodies and self.touching(contact_bodies):
                return True
        return False

    def touching(self, bodies: tuple[int, ...]) -> bool:
        """True when the drone has a contact point with any of ``bodies``."""
        p = self._p
        for b in bodies:
            if p.getContactPoints(bodyA=self.body, bodyB=b, physicsClientId=self.client):
                return True
        return False


def configure_physics(client: int, cfg: DroneConfig) -> None:
    """Gravity and time stepping for the drone: control ticks of 1/control_hz, physics at physics_hz."""
    p = import_pybullet()
    p.setGravity(0.0, 0.0, -GRAVITY, physicsClientId=client)
    p.setPhysicsEngineParameter(
        fixedTimeStep=1.0 / cfg.control_hz,
        numSubSteps=cfg.physics_hz // cfg.control_hz,
        physicsClientId=client,
    )
