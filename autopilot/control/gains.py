"""Controller gains as parameters: the SMC_* / PID_* parameters ↔ `SmcParams` (per medium) and the PID parameters.

One definition: the controllers' own defaults (`smc_params_for("air"|"water")`, `PidParams()`; docs/control.md §3, §4)
give the parameter defaults (`GAIN_PARAMETER_DEFAULTS`, read by `autopilot.params.store`), and `gains_from_params` maps
the parameters back, so a store at its defaults builds exactly the default controllers. The SMC switching gain K_s
differs per medium (air: the weight-mismatch bound; water: the current drag), hence SMC_AIR_KS_* / SMC_WAT_KS_*; the
joint rows of K_s scale by SMC_KS_JSCALE. The boundary layer Φ is derived from the sample rate (`smc.boundary_layer`);
its parameter is the loop ratio SMC_LAYER_RAT.

Controllers (`CONTROLLER_KINDS`, CTRL_TYPE 0, 1, 2): "smc"; "pid", the fair PID (`pid.MatchedPidParams`: gains matched
to the SMC of the same domain, so the SMC_* parameters set them too, plus PID_FAIR_KI; docs/control.md (4.2)-(4.4));
"pid-plain", the paper's plain PID reproduced (`pid.PidParams`, the PID_W_* ... PID_GRAV_FF parameters; (4.1)).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from autopilot.control.kinds import CONTROLLER_KINDS
from autopilot.control.pid import MatchedPidParams, PidParams
from autopilot.control.smc import AIR_K_S, WATER_K_S, SmcParams, smc_params_for

__all__ = ["CONTROLLER_KINDS", "ControllerGains", "GAIN_PARAMETER_DEFAULTS", "gains_from_params"]
SMC_MODE_OF_MEDIUM = {"air": "vehicle", "water": "full"}  # FLY holds the arm; SWIM controls all 12 DOFs
JOINT_K_S = tuple(WATER_K_S[6:])
if tuple(AIR_K_S[6:]) != JOINT_K_S:
    raise ImportError("SMC_KS_JSCALE assumes the same joint K_s in air and water")


def _field_defaults(cls: type) -> dict:
    return {f.name: f.default for f in dataclasses.fields(cls) if f.default is not dataclasses.MISSING}


def _parameter_defaults() -> dict[str, float]:
    """Parameter name -> default value, read from the controllers' dataclass defaults."""
    smc, pid, fair = _field_defaults(SmcParams), _field_defaults(PidParams), _field_defaults(MatchedPidParams)
    w_pid = np.broadcast_to(np.asarray(pid["bandwidth_rad_s"], float), (12,))
    return {
        "CTRL_TYPE": CONTROLLER_KINDS.index("smc"),
        "SMC_LAM_P": smc["lambda_p"], "SMC_LAM_O": smc["lambda_o"], "SMC_LAM_Q": smc["lambda_q"],
        "SMC_KD": smc["k_d"],
        "SMC_AIR_KS_F": AIR_K_S[0], "SMC_AIR_KS_M": AIR_K_S[3],
        "SMC_WAT_KS_F": WATER_K_S[0], "SMC_WAT_KS_M": WATER_K_S[3],
        "SMC_KS_JSCALE": 1.0,  # multiplier of JOINT_K_S
        "SMC_LAYER_RAT": smc["layer_ratio"], "SMC_JHOLD_W": smc["joint_hold_bandwidth_rad_s"],
        "PID_W_POS": float(w_pid[0]), "PID_W_ATT": float(w_pid[3]), "PID_W_JNT": float(w_pid[6]),
        "PID_DAMP": pid["damping_ratio"], "PID_KI_RAT": pid["integral_ratio"],
        "PID_I_MSCALE": 1.0,  # multiplier of PidParams.integral_margin
        "PID_GRAV_FF": int(pid["gravity_feedforward"]),
        "PID_FAIR_KI": fair["integral_ratio"],
    }


GAIN_PARAMETER_DEFAULTS: dict[str, float] = _parameter_defaults()


@dataclass(frozen=True)
class ControllerGains:
    """What the control stack builds its FLY/SWIM controllers from (the DRIVE laws keep their own defaults; the
    fair land PID takes PID_FAIR_KI)."""

    kind: str  # one of CONTROLLER_KINDS
    smc_air: SmcParams
    smc_water: SmcParams
    pid: PidParams  # "pid-plain"
    pid_fair_integral_ratio: float = _field_defaults(MatchedPidParams)["integral_ratio"]  # "pid"

    @classmethod
    def defaults(cls, kind: str, dt_s: float) -> ControllerGains:
        return cls(kind, smc_params_for("air", dt_s=dt_s), smc_params_for("water", dt_s=dt_s), PidParams(dt_s=dt_s))

    def smc_for(self, medium: str) -> SmcParams:
        """The SMC parameters of `medium` ("air" FLY, "water" SWIM)."""
        return {"air": self.smc_air, "water": self.smc_water}[medium]

    def pid_for(self, medium: str) -> PidParams | MatchedPidParams:
        """The FLY ("air") / SWIM ("water") PID parameters of a PID kind: the fair PID's are matched to that domain's
        SMC in its mode (`SMC_MODE_OF_MEDIUM`), the plain PID's are the same in both."""
        if self.kind == "pid":
            return MatchedPidParams(self.smc_for(medium), SMC_MODE_OF_MEDIUM[medium], self.pid_fair_integral_ratio)
        return self.pid

    def summary(self) -> str:
        """Short text naming the controller and its main gains (fits one 50-character STATUSTEXT with a prefix)."""
        if self.kind == "smc":
            a, w = self.smc_air, self.smc_water
            return f"SMC L{a.lambda_p:g}/{a.lambda_o:g}/{a.lambda_q:g} KD{a.k_d:g} KsA{a.k_s[0]:g}/{a.k_s[3]:g} " \
                   f"KsW{w.k_s[0]:g}/{w.k_s[3]:g}"
        if self.kind == "pid":
            return f"PID fair (SMC-matched) ki{self.pid_fair_integral_ratio:g}"
        p = self.pid
        w = np.broadcast_to(np.asarray(p.bandwidth_rad_s, float), (12,))
        return f"PIDplain w{w[0]:g}/{w[3]:g}/{w[6]:g} z{p.damping_ratio:g} ki{p.integral_ratio:g}"


def _k_s(force: float, moment: float, joint_scale: float) -> tuple[float, ...]:
    return (force,) * 3 + (moment,) * 3 + tuple(joint_scale * k for k in JOINT_K_S)


def gains_from_params(store, dt_s: float, kind: str | None = None) -> ControllerGains:
    """Gains of the parameter store (`kind` None: CTRL_TYPE). Defaults give `ControllerGains.defaults`."""
    g = store.get
    kind = kind if kind is not None else CONTROLLER_KINDS[int(g("CTRL_TYPE"))]
    common = {"lambda_p": g("SMC_LAM_P"), "lambda_o": g("SMC_LAM_O"), "lambda_q": g("SMC_LAM_Q"), "k_d": g("SMC_KD"),
              "layer_ratio": g("SMC_LAYER_RAT"), "joint_hold_bandwidth_rad_s": g("SMC_JHOLD_W"), "dt_s": dt_s}
    js = g("SMC_KS_JSCALE")
    air = smc_params_for("air", k_s=_k_s(g("SMC_AIR_KS_F"), g("SMC_AIR_KS_M"), js), **common)
    water = smc_params_for("water", k_s=_k_s(g("SMC_WAT_KS_F"), g("SMC_WAT_KS_M"), js), **common)
    margin = tuple(g("PID_I_MSCALE") * m for m in PidParams().integral_margin)
    pid = PidParams(bandwidth_rad_s=(g("PID_W_POS"),) * 3 + (g("PID_W_ATT"),) * 3 + (g("PID_W_JNT"),) * 6,
                    damping_ratio=g("PID_DAMP"), integral_ratio=g("PID_KI_RAT"), integral_margin=margin,
                    gravity_feedforward=bool(g("PID_GRAV_FF")), dt_s=dt_s)
    return ControllerGains(kind, air, water, pid, g("PID_FAIR_KI"))
