"""Closed-loop run results: the recorded series, their units, and the result files.

    res.series["q_radps"], res.metrics["rms_tracking_error_radps"]
    res.save("out.npz")                       # every plotted signal + scenario + metrics (or .csv)
    header, series = load_result("out.npz")

Series keys (plain numpy float64 arrays, thesis units, body FRD; see :data:`SERIES_UNITS`) are the
format orni.metrics and orni.report consume; the MCAP reader produces the same dict.
"""
from __future__ import annotations

import io
import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from orni_sim.base.errors import ConfigError
from orni_sim.base.layout import F, Layout

#: every recorded series and its unit (name suffix carries the unit too)
SERIES_UNITS = {
    "t_s": "s",
    "u_fts": "ft/s", "v_fts": "ft/s", "w_fts": "ft/s", "airspeed_fts": "ft/s",
    "alpha_rad": "rad", "beta_rad": "rad",
    "phi_rad": "rad", "theta_rad": "rad", "psi_rad": "rad",
    "p_radps": "rad/s", "q_radps": "rad/s", "r_radps": "rad/s",
    "qdot_radps2": "rad/s^2",
    "x_ned_ft": "ft", "y_ned_ft": "ft", "z_ned_ft": "ft",
    "flap_angle_rad": "rad",
    "wing_moment_lbf_ft": "lbf ft", "tail_moment_lbf_ft": "lbf ft",
    "tail_pitch_rad": "rad", "tail_roll_rad": "rad",            # applied during the step ending at t
    "q_cmd_radps": "rad/s", "q_model_radps": "rad/s", "qdot_model_radps2": "rad/s^2",
    "tracking_error_radps": "rad/s", "pid_output_radps2": "rad/s^2",
    "adaptive_bias_radps2": "rad/s^2", "pseudo_control_radps2": "rad/s^2",
    "modelling_error_radps2": "rad/s^2", "control_effectiveness_lbf_ft_per_rad": "lbf ft/rad",
    "tail_pitch_cmd_rad": "rad", "tail_roll_cmd_rad": "rad", "sideslip_error_rad": "rad",
    "tail_pitch_saturated": "bool", "tail_pitch_rate_limited": "bool", "tail_roll_saturated": "bool",
    "inverse_guard_active": "bool", "adaptive_bias_limited": "bool",
    "cm_alpha_scale": "1", "tail_effectiveness": "1",
}

#: the recorded series as the lane loop's columns (one field per series, in SERIES_UNITS' order)
SERIES = Layout("series", [F(k, unit=u, kind="flag" if u == "bool" else "float") for k, u in SERIES_UNITS.items()])


@dataclass
class RunResult:
    scenario: dict
    series: dict
    metrics: dict
    diverged: bool
    divergence_time_s: "float | None"
    divergence_reason: str
    wall_time_s: float
    sim_time_s: float
    control_dt_s: float
    meta: dict = field(default_factory=dict)

    @property
    def real_time_factor(self) -> float:
        """Simulated time actually run (up to a divergence) / wall time."""
        return self.sim_time_s / self.wall_time_s if self.wall_time_s > 0 else math.inf

    def header(self) -> dict:
        return {"scenario": self.scenario, "metrics": self.metrics, "diverged": self.diverged,
                "divergence_time_s": self.divergence_time_s, "divergence_reason": self.divergence_reason,
                "wall_time_s": self.wall_time_s, "sim_time_s": self.sim_time_s,
                "control_dt_s": self.control_dt_s, "meta": self.meta, "units": SERIES_UNITS}

    def save(self, path: "str | Path") -> Path:
        """Write ``.npz`` (arrays + a JSON header under key ``header_json``) or ``.csv``."""
        p = Path(path)
        p.parent.mkdir(parents=True, exist_ok=True)
        if p.suffix == ".csv":
            keys = list(self.series)
            arr = np.column_stack([np.asarray(self.series[k], dtype=float) for k in keys])
            with p.open("w", encoding="utf-8") as fh:
                fh.write("# " + json.dumps({k: v for k, v in self.header().items() if k != "units"}) + "\n")
                fh.write(",".join(keys) + "\n")
                np.savetxt(fh, arr, delimiter=",", fmt="%.17g")
        else:
            if p.suffix != ".npz":
                raise ConfigError(f"-o {p}: result file must end in .npz or .csv")
            buf = io.BytesIO()
            np.savez_compressed(buf, header_json=np.array(json.dumps(self.header())), **self.series)
            p.write_bytes(buf.getvalue())
        return p


def load_result(path: "str | Path") -> tuple[dict, dict]:
    """(header, series) from a ``.npz`` written by :meth:`RunResult.save`."""
    p = Path(path)
    if not p.is_file():
        raise ConfigError(f"{p}: file not found")
    try:
        with np.load(p, allow_pickle=False) as z:
            header = json.loads(str(z["header_json"]))
            series = {k: z[k] for k in z.files if k != "header_json"}
    except Exception as exc:  # noqa: BLE001
        raise ConfigError(f"{p}: not an orni result file: {type(exc).__name__}") from None
    return header, series
