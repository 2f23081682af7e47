"""`PhysicsConfig`: every setting of the physical world in one dataclass, so experiments (and the transfer
engineer's noise, slip and actuator-limit options) extend it by adding fields rather than arguments."""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Literal

from agv_mujoco.core.typed_config import NonNegativeFloat, PositiveFloat, PositiveInt, UnitFloat, check_fields

Localisation = Literal["truth", "floor_codes", "odometry", "odometry+map", "odometry+scan"]
LOCALISATIONS: tuple[str, ...] = ("truth", "floor_codes", "odometry", "odometry+map", "odometry+scan")
"""How the AGV knows its pose (`PhysicsConfig.localisation`; docs/explanation/localisation.md):

- ``truth``: the simulator's pose. For ablations and speed only: no real AGV has it.
- ``floor_codes``: dead reckoning (wheel encoders, gyro) re-anchored by a 2-D code at every cell centre
  (floor_codes.py), as Kiva-style AGVs.
- ``odometry``: dead reckoning alone; it drifts.
- ``odometry+map``: dead reckoning corrected at each cell arrival by the rangefinders against the known map
  (map_ranging.py), for fleets that plan on a map.
- ``odometry+scan``: dead reckoning corrected after each move by matching a LiDAR scan against what the AGV has
  scanned this episode (scan_matching.py): no map, no codes."""



@dataclass(frozen=True)
class PhysicsConfig:
    """Settings of `MujocoWorld`; the defaults are the ones measured in docs/explanation/physics.md."""

    timestep: PositiveFloat = 0.005
    """Physics step (s). Under `implicitfast` 5 ms keeps the wheel servos and tyre contacts stable with the same
    outcome as 2 ms (0 timeouts, end errors under 1 cm) at 2.5x fewer steps; 10 ms times out (physics docs)."""
    control_hz: PositiveFloat = 50.0
    """Wheel controller rate; the physics runs timestep-sized steps in C between two ticks."""
    max_speed: PositiveFloat = 1.2
    """Top travel speed (m/s)."""
    max_accel: PositiveFloat = 2.0
    """Travel acceleration and braking limit (m/s^2); well under the tyres' grip (about 4 m/s^2 here)."""
    max_turn_rate_deg: PositiveFloat = 180.0
    """Top yaw rate when turning in place (deg/s)."""
    max_turn_accel_deg: PositiveFloat = 720.0
    """Yaw acceleration limit (deg/s^2)."""
    turn_gain: NonNegativeFloat = 20.0
    """Yaw rate per radian of heading error (1/s) in the last degrees of a turn, where the braking curve flattens."""
    heading_gain: NonNegativeFloat = 8.0
    """Yaw rate per radian of heading error (1/s) while driving."""
    cross_track_gain: NonNegativeFloat = 12.0
    """Yaw rate per metre of cross-track error per m/s of speed (1/m^2) while driving."""
    approach_gain: NonNegativeFloat = 10.0
    """Speed per metre of remaining distance (1/s) in the last centimetres, where the braking curve flattens."""
    position_tolerance: PositiveFloat = 0.02
    """A primitive ends when the AGV is this close to the target cell centre (m) ..."""
    heading_tolerance_deg: PositiveFloat = 2.0
    """... and this close to the target heading (deg) ..."""
    settle_speed: PositiveFloat = 0.05
    """... and moving slower than this (m/s): the wheels then stop it within about a millimetre ..."""
    settle_rate_deg: PositiveFloat = 5.0
    """... and turning slower than this (deg/s), which the wheels stop within about 0.1 degree."""
    timeout_factor: PositiveFloat = 2.0
    """A rotation or a drive that has not ended after `timeout_factor` times its ideal duration (the trapezoidal
    profile at the speed and acceleration limits, so it grows with the cell size) ..."""
    timeout_slack: PositiveFloat = 1.0
    """... plus this much simulated time (s) stops and reports a timeout (a 1 m move: 2 x 1.43 + 1 = 3.9 s)."""
    reverse: bool = True
    """Drive backwards instead of turning 180 degrees: the AGV is symmetric, with rangefinders front and back."""
    start_heading_deg: float | None = 0.0
    """Heading at reset (0 faces +x, i.e. 'right'); None draws one of the four axis headings from the reset rng."""
    rangefinder_range: PositiveFloat = 8.0
    """Range limit of the rangefinders (m), a typical time-of-flight distance sensor's: farther surfaces read as a
    miss (-1). Must exceed the cell size less the sensor offset, or a shelf in the next cell could not be told from
    one beyond it."""
    rangefinder_noise: NonNegativeFloat = 0.0
    """Disturbance, off by default: std (m) of Gaussian noise on every rangefinder hit (disturbances.py)."""
    floor_friction: PositiveFloat | None = None
    """Disturbance, off by default: tyre-floor sliding friction (1.0 in agv.xml); lower values make the wheels slip."""
    wheel_torque_limit: PositiveFloat | None = None
    """Disturbance, off by default: the wheel servos' torque cap (N m; 12 in agv.xml)."""
    payload_mass: NonNegativeFloat = 0.0
    """Disturbance, off by default: a load (kg) on the deck, a box of the deck's footprint (disturbances.py)."""
    actuator_latency: NonNegativeFloat = 0.0
    """Disturbance, off by default: seconds between a wheel command and the motors acting on it, in whole control
    ticks (rounded to 1 / control_hz)."""
    latency_compensation: bool = True
    """With `actuator_latency`: the primitives steer and brake on the pose the commands still queued for the motors
    will reach (a Smith predictor, controller.py); false steers on the current pose, which overshoots every stop."""
    localisation: Localisation | None = None
    """How the AGV knows its pose: one of `LOCALISATIONS` (truth, floor_codes, odometry, odometry+map,
    odometry+scan). Everything it decides on (its cell, the LiDAR's registration, its memory, Eq. 2) comes from that
    estimate; the truth is used only by the physics, contact counting, ground-truth log topics and the video. None
    reads the older flags, which stay as aliases (`localisation_mode`): `floor_codes` -> floor_codes, `map_ranging`
    -> odometry+map, `odometry` -> odometry, none of them -> truth (the default: the single-AGV world's earlier
    figures are measured on it); in the fleet `odometry` alone keeps meaning odometry+map, its default. Given, it
    refuses older flags that contradict it."""
    scan_match_beams: PositiveInt = 180
    """With odometry+scan: beams of the LiDAR sweep the scan matcher uses (the observation keeps its own
    `MDPConfig.lidar_beams`): a real 2-D LiDAR's 2 degrees."""
    scan_match_range: PositiveFloat = 8.0
    """With odometry+scan: the range (m) of that sweep."""
    scan_match_sweeps: PositiveInt = 1
    """With odometry+scan: sweeps the AGV takes standing still after each move (and at its start pose), averaged
    beam by beam into the one the scan matcher matches, `scan_match_sweep_hz` apart.  Why more than one: with range
    noise a single sweep fixes the pose only to a few centimetres, the noise of k sweeps averages down by sqrt(k),
    and the AGV pays (k - 1) / `scan_match_sweep_hz` seconds per move standing (docs/explanation/localisation.md)."""
    scan_match_sweep_hz: PositiveFloat = 25.0
    """The LiDAR's sweep rate (Hz) when `scan_match_sweeps` > 1: a safety laser scanner's 25 Hz; at most
    `control_hz`, whose ticks it is counted in."""
    odometry: bool = False
    """Alias (see `localisation`): the AGV's cell (and the pose its primitives steer on) from integrated wheel
    encoders instead of the true pose (odometry.py); off by default."""
    odometry_noise: NonNegativeFloat = 0.01
    """With `odometry`: std of the relative error of each wheel's encoder increment per control tick."""
    odometry_gyro: bool = True
    """With `odometry`: the heading from the chassis gyro (`odometry.Gyro`) rather than from the difference of the
    wheel encoders, which slip unseen when the AGV turns in place; distance comes from the encoders either way."""
    gyro_noise_density: NonNegativeFloat = 0.014
    """Gyro white rate noise (deg/s/sqrt(Hz)): a consumer-grade MEMS IMU's (Bosch BMI088: 0.014)."""
    gyro_bias: NonNegativeFloat = 0.003
    """Std (deg/s) of the gyro bias left after the standstill calibration, drawn per reset: about 10 deg/h, five times
    the BMI088's bias stability."""
    gyro_scale_error: NonNegativeFloat = 0.002
    """Std of the gyro's relative scale-factor error, drawn per reset (0.2 %)."""
    floor_codes: bool = False
    """Alias of localisation floor_codes: a 2-D code on the floor at every free cell centre, read by a downward
    camera under the AGV that replaces the estimate with the measured pose (floor_codes.py, as Kiva-style AGVs);
    off by default."""
    floor_code_range: PositiveFloat = 0.04
    """How far (m) the camera may be from a code's centre and still read it: its field of view less the code."""
    floor_code_noise: NonNegativeFloat = 0.002
    """Std (m) of the camera's measured offset from a code, per axis."""
    floor_code_heading_noise_deg: NonNegativeFloat = 0.2
    """Std (deg) of the camera's measured heading relative to a code."""
    floor_code_heading_gain: UnitFloat = 0.1
    """With floor codes and the gyro: the share of each reading's heading the estimate takes (a complementary
    filter; 1 replaces it). The gyro drifts a few thousandths of a degree between two codes, a reading is off by
    `floor_code_heading_noise_deg`: taken whole, that noise turns the LiDAR's registered beams by as much (0.2
    degrees is 3 cm at 8 m), which moved the memory across cell corners in one physical episode in ten."""
    map_ranging: bool | None = None
    """Alias of localisation odometry+map, with `odometry`: correct the estimate at each cell arrival from the
    rangefinders against the known map (a shelf face or wall the map puts along a ray; map_ranging.py). None is the
    world's default: on in the fleet, whose execution layer plans on the map; off in the single-AGV world, whose
    figures are measured without it."""

    def __post_init__(self) -> None:
        check_fields(self)  # each field's declared type and range
        self._check_localisation()
        if self.steps_per_tick < 1:
            raise ValueError(f"control_hz {self.control_hz} is faster than the physics step {self.timestep} s")
        if self.scan_match_sweep_hz > self.control_hz:
            raise ValueError(f"scan_match_sweep_hz {self.scan_match_sweep_hz} is faster than control_hz "
                             f"{self.control_hz}, whose ticks the sweeps are counted in")

    def _check_localisation(self) -> None:
        """Refuse an explicit `localisation` that the older flags contradict."""
        chosen, implied = self.localisation, self._implied_localisation()
        if chosen is None:
            return
        compatible = implied in ("truth", chosen) or (implied == "odometry" and chosen in ("odometry+scan",
                                                                                           "odometry+map"))
        if not compatible or (self.map_ranging and chosen != "odometry+map"):
            raise ValueError(f"localisation={chosen!r} contradicts the older flags odometry={self.odometry}, "
                             f"floor_codes={self.floor_codes}, map_ranging={self.map_ranging} (which mean {implied!r})"
                             "; give only localisation")

    def _implied_localisation(self) -> str:
        if self.floor_codes:
            return "floor_codes"
        if self.map_ranging:
            return "odometry+map"
        return "odometry" if self.odometry else "truth"

    @property
    def localisation_mode(self) -> str:
        """The localisation in force: `localisation`, or what the older flags mean when it is None."""
        return self.localisation if self.localisation is not None else self._implied_localisation()

    @property
    def dead_reckoning(self) -> bool:
        """Whether the AGV acts on its own pose estimate (every mode but truth)."""
        return self.localisation_mode != "truth"

    @property
    def reads_floor_codes(self) -> bool:
        return self.localisation_mode == "floor_codes"

    def map_ranging_on(self, world_default: bool) -> bool:
        """Whether the estimate is corrected against the known map: odometry+map, or the older flags `odometry` (or
        `floor_codes`) with `map_ranging` unset in a world whose default is on (the fleet's; the single-AGV world's
        is off)."""
        if self.localisation_mode == "odometry+map":
            return True
        return world_default and self.localisation is None and self.map_ranging is None and self.dead_reckoning

    @property
    def scan_matching(self) -> bool:
        """Whether the estimate is corrected by matching LiDAR scans against the episode's own scans."""
        return self.localisation_mode == "odometry+scan"

    @property
    def steps_per_tick(self) -> int:
        """Physics steps between two controller ticks."""
        return round(1.0 / (self.control_hz * self.timestep))

    def to_dict(self) -> dict:
        return asdict(self)
