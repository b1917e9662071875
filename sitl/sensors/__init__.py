"""Sensor models of the plant: each is a function (PlantData snapshot, params, rng) -> reading.

`SensorSuite` samples all of them once per lockstep step and assembles the `mav_bridge.hil.SensorFrame`
the HIL server sends: IMU, magnetometer and pressure every step; GPS, DVL, acoustic fix, ESC telemetry and
the battery monitor's reading each on its own period (`*_period_steps`); the acoustic fix arrives
`AcousticParams.latency_s` after it was measured. Ground truth (HIL_STATE_QUATERNION, ODOMETRY,
AVVMS_CONTACT_STATE, and the true thrust in AVVMS_DRIVE_STATE) only with `truth_link`. Every sensor
draws from its own child of the injected generator, so one seed gives one noise stream per sensor whatever
the rates or the fix states.
"""

from __future__ import annotations

import dataclasses
import math
from collections import deque
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from mav_bridge.hil import (
    AcousticFix,
    BatteryStatus,
    ContactState,
    GeodeticOrigin,
    GroundTruth,
    ImuBaro,
    Odometry,
    SensorFrame,
)
from sitl.sensors.acoustic import AcousticParams, read_acoustic
from sitl.sensors.baro import BaroParams, draw_turn_on_offset_pa, read_baro
from sitl.sensors.dvl import DvlParams, read_dvl
from sitl.sensors.encoders import DRIVE_NOISE_DRAWS, JOINT_NOISE_DRAWS, EncoderParams, read_drives, read_joints
from sitl.sensors.esc import read_esc
from sitl.sensors.gps import GpsParams, read_gps
from sitl.sensors.imu import (
    IMU_NOISE_DRAWS,
    ImuParams,
    ImuState,
    read_imu,
    rotation_body_to_ned,
    rotation_rows,
    specific_force_frd,
)
from sitl.sensors.mag import MagParams, read_mag

__all__ = ["SensorParams", "SensorSuite", "ImuParams", "MagParams", "BaroParams", "GpsParams", "EncoderParams",
           "DvlParams", "AcousticParams"]

Vec3 = tuple[float, float, float]


@dataclass(frozen=True)
class SensorParams:
    """All sensor parameters and the periods (in lockstep steps; at 125 Hz): HIL_GPS every `gps_period_steps`
    (12 = 10.4 Hz), DVL every `dvl_period_steps` (12), acoustic fix measured every `acoustic_period_steps`
    (125 = 1 Hz), ESC telemetry every `esc_period_steps` (5 = 25 Hz), BATTERY_STATUS every
    `battery_period_steps` (25 = 5 Hz). `truth_link`: also send the plant's ground truth (docs/hil.md §6)."""

    imu: ImuParams = field(default_factory=ImuParams)
    mag: MagParams = field(default_factory=MagParams)
    baro: BaroParams = field(default_factory=BaroParams)
    gps: GpsParams = field(default_factory=GpsParams)
    encoders: EncoderParams = field(default_factory=EncoderParams)
    dvl: DvlParams = field(default_factory=DvlParams)
    acoustic: AcousticParams = field(default_factory=AcousticParams)
    gps_period_steps: int = 12
    dvl_period_steps: int = 12
    acoustic_period_steps: int = 125
    esc_period_steps: int = 5
    battery_period_steps: int = 25
    truth_link: bool = False

    @classmethod
    def for_world(cls, origin: GeodeticOrigin, water_surface_z: float, gravity_m_s2: float,
                  water_density_kg_m3: float, gps_antenna_m: Vec3 = (0.0, 0.0, 0.0), dvl_m: Vec3 = (0.0, 0.0, 0.0),
                  gps_period_steps: int = 12, dvl_period_steps: int = 12, acoustic_period_steps: int = 125,
                  esc_period_steps: int = 5, battery_period_steps: int = 25,
                  truth_link: bool = False) -> SensorParams:
        """Default noise figures placed in a world (home, water surface NED z, the plant's g and rho) and on the
        vehicle (GPS antenna and DVL transducer lever arms, body FRD, m: `desc.sensors`)."""
        def steps(n: int) -> int:
            return max(1, int(n))

        return cls(imu=ImuParams(gravity_m_s2=gravity_m_s2),
                   baro=BaroParams(home_alt_m=origin.alt_m, water_surface_z=water_surface_z,
                                   water_density_kg_m3=water_density_kg_m3, gravity_m_s2=gravity_m_s2),
                   gps=GpsParams(origin=origin, water_surface_z=water_surface_z,
                                 antenna_frd_m=tuple(float(c) for c in gps_antenna_m)),
                   dvl=DvlParams(transducer_frd_m=tuple(float(c) for c in dvl_m), water_surface_z=water_surface_z),
                   acoustic=AcousticParams(origin=origin, water_surface_z=water_surface_z),
                   gps_period_steps=steps(gps_period_steps), dvl_period_steps=steps(dvl_period_steps),
                   acoustic_period_steps=steps(acoustic_period_steps), esc_period_steps=steps(esc_period_steps),
                   battery_period_steps=steps(battery_period_steps), truth_link=bool(truth_link))


    def with_biases(self, biases: Any) -> SensorParams:
        """These parameters with the plant's drawn calibration residuals (`sitl.model.SensorBiases`): the
        magnetometer's hard iron, the DVL's velocity scale factor and the joint encoders' zero offsets."""
        return dataclasses.replace(
            self, mag=dataclasses.replace(self.mag, hard_iron_gauss=tuple(biases.mag_hard_iron_gauss)),
            dvl=dataclasses.replace(self.dvl, velocity_scale=float(biases.dvl_velocity_scale)),
            encoders=dataclasses.replace(self.encoders, joint_offset_rad=tuple(biases.joint_encoder_offset_rad)))


def ground_truth(data: Any, origin: GeodeticOrigin, wind_ned: np.ndarray, gravity_m_s2: float,
                 rot: np.ndarray | None = None) -> GroundTruth:
    """Noise-free state of the plant snapshot for HIL_STATE_QUATERNION (`rot`: R of the snapshot if the caller has
    it)."""
    quat_xyzw = np.asarray(data.q[3:7], dtype=float)
    if rot is None:
        rot = rotation_body_to_ned(quat_xyzw)
    vel_ned = rot @ np.asarray(data.v[0:3], dtype=float)
    lat, lon, alt = origin.to_geodetic(np.asarray(data.q[0:3], dtype=float))
    return GroundTruth(quat_wxyz=np.roll(quat_xyzw, 1), rates_frd=np.asarray(data.v[3:6], dtype=float), lat_deg=lat,
                       lon_deg=lon, alt_m=alt, vel_ned_m_s=vel_ned,
                       airspeed_m_s=float(np.linalg.norm(vel_ned - np.asarray(wind_ned))),
                       specific_force_frd=specific_force_frd(data, gravity_m_s2, rot))


def odometry(data: Any) -> Odometry:
    """Noise-free state of the plant snapshot for ODOMETRY: world NED position about the origin (home),
    attitude w, x, y, z, body FRD velocity and rates (pinocchio's LOCAL base velocity)."""
    return Odometry(position_ned_m=np.asarray(data.q[0:3], dtype=float).copy(),
                    quat_wxyz=np.roll(np.asarray(data.q[3:7], dtype=float), 1),
                    vel_body_frd_m_s=np.asarray(data.v[0:3], dtype=float).copy(),
                    rates_frd=np.asarray(data.v[3:6], dtype=float).copy())


def contact_state(data: Any) -> ContactState:
    mask = data.contact_mask
    if not np.isscalar(mask):  # a boolean array per unit
        mask = int(sum(1 << i for i, touching in enumerate(np.asarray(mask).reshape(-1)) if touching))
    return ContactState(np.asarray(data.normal_force, dtype=float), int(mask), float(data.submerged_fraction))


class NoiseBlock:
    """The standard normals of one generator for the sensors read every step, drawn `rows` steps at a time: row k
    is the next `width` values of the stream, the numbers `rng.standard_normal(width)` would give at step k."""

    def __init__(self, rng: np.random.Generator, width: int, rows: int = 256):
        self._rng, self._shape = rng, (rows, width)
        self._rows: list[list[float]] = []
        self._next = 0

    def next(self) -> list[float]:
        """The next step's `width` draws (Python floats)."""
        if self._next == len(self._rows):
            self._rows, self._next = self._rng.standard_normal(self._shape).tolist(), 0
        self._next += 1
        return self._rows[self._next - 1]


class SensorSuite:
    """Samples every sensor of one plant; holds the sensors' state (IMU biases, the pressure offset, the acoustic
    fixes in flight) and their generators."""

    def __init__(self, params: SensorParams, world: Any, rng: np.random.Generator):
        self.params = params
        self.world = world
        (self._imu_rng, self._mag_rng, self._baro_rng, self._gps_rng, self._enc_rng, self._dvl_rng,
         self._acoustic_rng) = rng.spawn(7)
        self.imu_state = ImuState.initial(params.imu, self._imu_rng)
        self.baro_offset_pa = draw_turn_on_offset_pa(params.baro, self._baro_rng)
        self._acoustic_in_flight: deque[AcousticFix] = deque()
        self._acoustic_latency_usec = int(round(params.acoustic.latency_s * 1e6))
        # the sensors read every step draw ahead; the periodic ones (GPS, DVL, acoustic) draw as they read
        self._imu_noise, self._mag_noise = NoiseBlock(self._imu_rng, IMU_NOISE_DRAWS), NoiseBlock(self._mag_rng, 3)
        self._baro_noise = NoiseBlock(self._baro_rng, 2)
        self._enc_noise = NoiseBlock(self._enc_rng, JOINT_NOISE_DRAWS + DRIVE_NOISE_DRAWS)  # joints, then drives

    def uses_battery(self, step_index: int) -> bool:
        """Whether the frame of step `step_index` carries the battery monitor's reading (BATTERY_STATUS, or the
        ESC supply voltage): `read` ignores `battery` on other steps."""
        p = self.params
        return step_index % p.battery_period_steps == 0 or step_index % p.esc_period_steps == 0

    def read(self, data: Any, step_index: int, time_usec: int, dt_s: float,
             battery: BatteryStatus | None = None) -> SensorFrame:
        """The sensor frame of step `step_index` (sim time `time_usec`, control period `dt_s`); `battery` is the
        pack monitor's reading if the plant has a battery. Call once per step taken, in order."""
        p = self.params
        rows = rotation_rows(data.q[3:7])  # shared by every sensor of this snapshot (Python floats)
        imu = read_imu(data, p.imu, self.imu_state, dt_s, self._imu_rng, rows, self._imu_noise.next())
        baro = read_baro(data, p.baro, self._baro_rng, self.baro_offset_pa, self._baro_noise.next())
        imu_baro = ImuBaro(imu.accel_frd, imu.gyro_frd, read_mag(data, p.mag, self._mag_rng, rows,
                                                                 self._mag_noise.next()),
                           baro.abs_pressure_pa, baro.pressure_alt_m, baro.temperature_c)
        gps_step, dvl_step = step_index % p.gps_period_steps == 0, step_index % p.dvl_period_steps == 0
        rot = np.array(rows) if gps_step or dvl_step or p.truth_link else None  # R for the array-based models
        gps = read_gps(data, p.gps, self._gps_rng, rot) if gps_step else None
        dvl = None
        if dvl_step:
            dvl = read_dvl(data, p.dvl, self.world, int(round(p.dvl_period_steps * dt_s * 1e6)), self._dvl_rng, rot)
        esc = None
        if step_index % p.esc_period_steps == 0:
            esc = read_esc(data, battery.voltage_v if battery is not None else math.nan)
        enc_noise = self._enc_noise.next()
        joints = read_joints(data, p.encoders, self._enc_rng, enc_noise[:JOINT_NOISE_DRAWS])
        drives = read_drives(data, p.encoders, self._enc_rng, p.truth_link,  # thrust: ground truth
                             enc_noise[JOINT_NOISE_DRAWS:])
        truth = odom = contact = None
        if p.truth_link:
            truth = ground_truth(data, p.gps.origin, self.world.wind_ned(np.asarray(data.q[0:3])),
                                 p.imu.gravity_m_s2, rot)
            odom, contact = odometry(data), contact_state(data)
        return SensorFrame(time_usec=time_usec, imu=imu_baro, gps=gps, truth=truth, joints=joints, drives=drives,
                           contact=contact, odometry=odom,
                           battery=battery if step_index % p.battery_period_steps == 0 else None,
                           dvl=dvl, acoustic=self._acoustic(data, step_index, time_usec), esc=esc)

    def _acoustic(self, data: Any, step_index: int, time_usec: int) -> AcousticFix | None:
        """Measure on acoustic steps; deliver the oldest fix in flight once `latency_s` has passed."""
        p = self.params
        if step_index % p.acoustic_period_steps == 0:
            fix = read_acoustic(data, p.acoustic, time_usec, self._acoustic_rng)
            if fix is not None:
                self._acoustic_in_flight.append(fix)
        if (self._acoustic_in_flight
                and time_usec - self._acoustic_in_flight[0].measured_usec >= self._acoustic_latency_usec):
            return self._acoustic_in_flight.popleft()
        return None
