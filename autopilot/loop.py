"""The autopilot process: HIL clock -> estimate -> commander (tasks, domain) -> control stack -> actuators.

The only module that knows every stage; it holds the side effects (sockets, files) and no maths.
Vehicle time comes from the plant's sensor stamps (never the wall clock).
The estimator is chosen by name (`AutopilotConfig.estimator`, autopilot.estimation.factory): "ekf" fuses the
HIL sensors, "truth" reads the plant's truth link (`avvms sitl --truth-link`); after each commander step it is
told the commanded unit thrusts (its land / water detectors compare them with the measured response).
A script (which arms the commander itself, past the GCS pre-arm checks) starts once the estimate has converged.
Per frame: estimate -> script (scenarios drive the commander directly) -> navigator (GCS modes, missions)
-> commander + control stack (`control`), the answer to the plant, then GCS server (receives, ACKs, failsafes,
streams) -> recorder (`publish`, while the plant integrates the next period).
The GCS heartbeat-loss failsafe is armed only once a GCS (MAV_TYPE_GCS) heartbeat has been seen, as in
PX4, so scripted runs without a ground station never trigger it; offboard loss and low battery apply always.
Failures (docs/faults.md): MAV_CMD_INJECT_FAILURE is forwarded to the plant through the HIL client; what the
estimator's failure detectors find is acted on here (`_react_to_failures`): a failed motor or servo is excluded from
the allocation (`ControlStack.failed`), a running domain transition is aborted on a failed servo, and every
finding is announced (STATUSTEXT CRITICAL); the failsafes (`modes/failsafe.py`) act on them in the GCS server.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from pathlib import Path
from typing import Protocol

import numpy as np

from autopilot.commander import Commander
from autopilot.control.base import Reference
from autopilot.control.gains import CONTROLLER_KINDS, gains_from_params
from autopilot.estimation.base import MOTOR, SERVO, Failure, VehicleEstimate
from autopilot.estimation.factory import make_estimator
from autopilot.estimation.sensor_estimator import EkfEstimator
from autopilot.gcs.server import SEVERITY_CRITICAL, SEVERITY_INFO, SEVERITY_WARNING, GcsServer
from autopilot.gcs.tlog import TlogWriter
from autopilot.hil_client import HilClient
from autopilot.mission.store import MissionStore
from autopilot.modes.navigation import Domain
from autopilot.navigation.inair_restart import InAirRestart
from autopilot.navigation.navigator import Navigator
from autopilot.params.store import ParamStore, default_specs
from autopilot.recorder import Recorder
from autopilot.snapshot import EndEffectorKinematics, SnapshotBuilder, battery_of, ee_state_of
from autopilot.stack import BevelMode, ControlStack, StackOutput
from autopilot.vehicle.description import VehicleDescription
from autopilot.vehicle.rigid_body import build_model
from autopilot.vehicle.worlds import DEFAULT_WORLD, world_geometry
from autopilot.vehicle_api import GeoPoint
from mav_bridge.defaults import DEFAULT_CONTROL_PERIOD_S, DEFAULT_HOME
from mav_bridge.hil import FaultInjection, GeodeticOrigin, SensorFrame

log = logging.getLogger(__name__)


class Script(Protocol):
    """A scripted sequence driving the commander (a scenario); `finished` ends the process when asked to."""

    phase: str
    finished: bool

    def update(self, estimate: VehicleEstimate, commander: Commander) -> None: ...

    def ee_target(self, t_s: float) -> np.ndarray | None: ...


@dataclass
class AutopilotConfig:
    hil_url: str = "tcp://127.0.0.1:4560"
    sysid: int = 1
    domain: Domain = Domain.DRIVE
    controller: str = "smc"
    estimator: str = "ekf"  # autopilot.estimation.factory.ESTIMATOR_KINDS
    world: str = DEFAULT_WORLD  # the world the estimator assumes (water surface)
    control_period_s: float = DEFAULT_CONTROL_PERIOD_S
    home: tuple[float, float, float] = DEFAULT_HOME
    record_path: Path | None = None
    exit_when_done: bool = False
    gcs_links: list = field(default_factory=list)  # autopilot.gcs.dispatcher.LinkSpec; empty: no GCS side
    params_path: Path | None = None
    mission_path: Path | None = None
    tlog_path: Path | None = None
    lockstep_spin_s: float = 0.0  # HilClient.spin_s: poll the HIL socket this long (s) before a blocking receive
    extra: dict = field(default_factory=dict)


class AutopilotLoop:
    """One autopilot: built once, then `step` per sensor frame (the lockstep callback)."""

    def __init__(self, desc: VehicleDescription, config: AutopilotConfig, script: Script | None = None):
        self.desc = desc
        self.config = config
        self.estimator = make_estimator(config.estimator, desc, GeodeticOrigin(*config.home), config.world)
        self.params = ParamStore(default_specs(), config.params_path)
        self.stack = ControlStack(desc, dt_s=config.control_period_s,
                                  gains=gains_from_params(self.params, config.control_period_s, config.controller))
        self.commander = Commander(desc, self.stack, config.domain,
                                   swim_submerged_fraction=lambda: self.params.get("DOM_SWIM_SUBM"))
        self._gains_pending = False
        self._bevel_mode_pending = False  # CA_BEVEL_OPT set while armed: applies at the next disarm
        self._apply_bevel_params(mode_too=True)
        self._pending: tuple[VehicleEstimate, StackOutput, Reference | None] | None = None  # for `publish`
        self._controller_kind = config.controller  # --controller (or CTRL_TYPE at start); a CTRL_TYPE set changes it
        self.script = script
        self._script_started = False  # a script starts once the estimate has converged (as arming waits for it)
        self.recorder = Recorder(config.record_path) if config.record_path else None
        self._fk_model = build_model(desc)
        self._fk_data = self._fk_model.createData()
        self._ee_kinematics = EndEffectorKinematics(self._fk_model)
        self._idle = (np.zeros(6), desc.drives.bevel_for_domain(Domain.DRIVE), np.zeros(6))
        self.navigator = Navigator(self.commander, self.params, MissionStore(config.mission_path),
                                   GeoPoint(*config.home), config.control_period_s)
        self.gcs: GcsServer | None = None
        self._hil: HilClient | None = None  # while `run` serves the plant: where failure injections go
        self._failures: tuple[Failure, ...] = ()  # the estimator's findings already acted on
        if config.gcs_links:
            tlog = TlogWriter(config.tlog_path) if config.tlog_path else None
            self.gcs = GcsServer(self.navigator, config.gcs_links, self.params, self.navigator.mission.missions,
                                 config.sysid, on_param_change=self._param_changed, tlog=tlog,
                                 storage_dir=config.params_path.parent if config.params_path else None,
                                 forward_fault=self._forward_fault)
            self.navigator.announce = lambda text: self.gcs.statustext(SEVERITY_INFO, text)
        self._battery = battery_of(None)
        self.in_air_restart = InAirRestart(desc, world_geometry(config.world), self.params.get("COM_INAIR_RST") == 1)
        self._snapshots = SnapshotBuilder(self.navigator, self._fk_model, self._fk_data, self.estimator.name)

    def step(self, frame: SensorFrame) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """One control step and its publication: (motor, bevel command, joint torque) for `frame`."""
        outputs = self.control(frame)
        self.publish()
        return outputs

    def control(self, frame: SensorFrame) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Estimate, script, navigator and control stack for `frame`; what they did is published by `publish`."""
        self._pending = None
        est = self.estimator.update(frame)
        if frame.battery is not None:
            self._battery = battery_of(frame.battery)
        if est is None:
            held = self.in_air_restart.bridge(frame.drives)  # a start in flight keeps the rotors' lift meanwhile
            return self._idle if held is None else held
        if self.in_air_restart.pending:
            self._judge_in_air(est)
        if est.status.failures is not self._failures:
            self._react_to_failures(est.status.failures)
        if self.script is not None and not self.script.finished and (self._script_started or est.status.converged):
            if not self._script_started:
                log.info("estimator %s converged at t=%.3f s: the script starts", self.estimator.name, est.t)
                self._script_started = True
            self.script.update(est, self.commander)
        if not self.commander.armed and self.commander.transition is None:
            if self._gains_pending:
                self._rebuild_controllers()
            if self._bevel_mode_pending:
                self._apply_bevel_params(mode_too=True)
        self.navigator.step(est)
        out, reference = self.commander.step(est)
        self.estimator.command_applied(out.thrust_n, out.motor, out.bevel_rad)
        self._pending = (est, out, reference)
        return out.motor, out.bevel_rad, out.joint_torque

    def _judge_in_air(self, est: VehicleEstimate) -> None:
        """The in-air restart decision on the first estimate (docs/crash_safety.md §1): in the air, the vehicle is
        taken over armed in HOLD, announced; the land detector, whose first verdict came before any collective was
        known, starts again."""
        verdict = self.in_air_restart.decide(est)
        if not verdict.in_air:
            log.info("start on the ground or water (%s)", verdict.reason)
            return
        self.navigator.recover_in_air(est, self.in_air_restart.ground_point_ned(est))
        if isinstance(self.estimator, EkfEstimator):
            self.estimator.land.reset()
        log.warning("in-air restart: rotors lift %.0f %% of the weight, lowest unit %.2f m above the ground",
                    100.0 * verdict.lift_fraction, verdict.height_m)
        text = f"In-air restart: armed, HOLD at {verdict.height_m:.1f} m, t={est.t:.2f} s"  # one 50-character chunk
        if self.gcs is not None:
            self.gcs.statustext(SEVERITY_CRITICAL, text)

    def publish(self) -> None:
        """The snapshot for the GCS side (streams, incoming commands for the next step) and the recorder row of
        the last `control` step, once. `run` calls it after the answer to the plant has been sent, so that it
        runs while the plant integrates the next period; the order of steps and GCS work is the same either way."""
        if self._pending is None:
            return
        (est, out, reference), self._pending = self._pending, None
        record = self.recorder is not None and reference is not None
        if self.gcs is None and not record:
            return
        q = est.state.q  # one compiled pass: the EE at the estimate (snapshot, recorder) and at the reference
        ee = self._ee_kinematics.evaluate(q, est.state.v, reference.q if record else q)
        if self.gcs is not None:
            self.gcs.step(self._snapshots.build(est, out, self._battery, ee_state_of(ee),
                                                self._ee_kinematics.base_rotation))
        if record:
            self._record(est, reference, out, ee)

    def _forward_fault(self, fault: FaultInjection) -> None:
        """MAV_CMD_INJECT_FAILURE accepted: to the plant before the next step answer."""
        if self._hil is None:
            log.warning("failure injection %s dropped: no HIL link", fault)
            return
        self._hil.send_fault(fault)

    def _react_to_failures(self, failures: tuple[Failure, ...]) -> None:
        """Act on the detectors' new findings (docs/faults.md §3) and announce them and the sensors back again."""
        new = [f for f in failures if f not in self._failures]
        back = [f for f in self._failures if f not in failures]
        self._failures = failures
        for f in new:
            log.warning("failure detected at t=%.3f s: %s (%s)", f.t_s, f.name, f.reason)
            if f.part in (MOTOR, SERVO):
                self.stack.failed[f.instance - 1] = True
            transition = self.commander.transition
            if f.part == SERVO and transition is not None:
                transition.abort()
                self._announce(SEVERITY_CRITICAL, f"Transition to {transition.target.name} aborted: {f.name} stuck")
            self._announce(SEVERITY_CRITICAL, f"Failure: {f.name} ({f.reason}) at t={f.t_s:.3f} s")
        for f in back:  # a sensor heard again, or every finding forgotten by an estimator restart (a new run)
            if f.part in (MOTOR, SERVO):
                self.stack.failed[f.instance - 1] = False
            self._announce(SEVERITY_INFO, f"Recovered: {f.name}")

    def _announce(self, severity: int, text: str) -> None:
        if self.gcs is not None:
            self.gcs.statustext(severity, text)
        else:
            log.warning("%s", text)

    def _param_changed(self, name: str, value: float) -> None:
        """Parameters read at each use (speeds, radii, altitudes, failsafes) need nothing here.

        CTRL_TYPE and the SMC_*/PID_* gains rebuild the FLY/SWIM/DRIVE controllers (`ControlStack.rebuild`) at
        once when disarmed; armed (or turning bevels) the value is stored and applied at the next disarm, so a
        controller never changes under a flying vehicle. A CTRL_TYPE set overrides --controller from then on.
        CA_BEVEL_OPT likewise (a switch to the fixed bevels would jump them); CA_BEVEL_MRG_* apply at once (the
        optimiser's next constraints; its bevels creep at the servo rate whatever the margin).
        """
        if name.startswith("CA_BEVEL"):
            self._bevel_param_changed(name, value)
            return
        if name != "CTRL_TYPE" and not name.startswith(("SMC_", "PID_")):
            return
        if name == "CTRL_TYPE":
            self._controller_kind = CONTROLLER_KINDS[int(value)]
        if self.commander.armed or self.commander.transition is not None:
            self._gains_pending = True
            self.gcs.statustext(SEVERITY_INFO, f"{name} = {value:g}: applies at the next disarm")
        else:
            self._rebuild_controllers()

    def _bevel_param_changed(self, name: str, value: float) -> None:
        busy = self.commander.armed or self.commander.transition is not None
        if name == "CA_BEVEL_OPT" and busy:
            self._bevel_mode_pending = True
            if self.gcs is not None:
                self.gcs.statustext(SEVERITY_INFO, f"{name} = {value:g}: applies at the next disarm")
        self._apply_bevel_params(mode_too=not busy)

    def _apply_bevel_params(self, *, mode_too: bool) -> None:
        """CA_BEVEL_MRG_F/M to the stack's bevel optimisers, and CA_BEVEL_OPT when `mode_too` (disarmed)."""
        mode = BevelMode(int(self.params.get("CA_BEVEL_OPT"))) if mode_too else self.stack.bevel_mode
        self.stack.configure_bevels(mode, self.params.get("CA_BEVEL_MRG_F"), self.params.get("CA_BEVEL_MRG_M"))
        if mode_too:
            self._bevel_mode_pending = False
            log.info("bevel mode %s, margins %.2f N, %.2f N m", mode.name, self.params.get("CA_BEVEL_MRG_F"),
                     self.params.get("CA_BEVEL_MRG_M"))

    def _rebuild_controllers(self) -> None:
        self._gains_pending = False
        try:
            gains = gains_from_params(self.params, self.config.control_period_s, self._controller_kind)
            self.stack.rebuild(gains)
        except ValueError as exc:
            log.warning("controller rebuild refused: %s", exc)
            if self.gcs is not None:
                self.gcs.statustext(SEVERITY_WARNING, f"Gains refused ({exc}); kept {self.stack.kind.upper()}")
            return
        log.info("controllers rebuilt: %s", gains)
        if self.gcs is not None:
            self.gcs.statustext(SEVERITY_INFO, f"Ctrl rebuilt: {gains.summary()}")

    def _record(self, est: VehicleEstimate, reference: Reference, out: StackOutput, ee: list[float]) -> None:
        """One recorder row; `ee`: `EndEffectorKinematics.evaluate` at the estimate and `reference.q`."""
        target = self.script.ee_target(est.t) if self.script is not None else None
        ee_d = ee[EndEffectorKinematics.REF_POSE] if target is None else target
        phase = self.script.phase if self.script is not None else ""
        self.recorder.record(est.t, phase, int(self.commander.domain), self.commander.armed, est.state.q,
                             reference.q, ee[EndEffectorKinematics.POSE], ee_d, out.wrench_body, out.joint_torque,
                             out.thrust_n, est.state.v[:3])

    def finished(self) -> bool:
        return bool(self.config.exit_when_done and self.script is not None and self.script.finished)

    def run(self, stop) -> None:
        client = HilClient(self.config.hil_url, sysid=self.config.sysid, spin_s=self.config.lockstep_spin_s)
        self._hil = client
        try:
            client.run(self.control, lambda: stop() or self.finished(), after=self.publish)
        finally:
            if self.recorder is not None:
                self.recorder.close()
            if self.gcs is not None:
                self.gcs.close()
