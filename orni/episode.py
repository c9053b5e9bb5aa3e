"""The closed loop in one process: a RunSpec's plant, controller and pilot, stepped together.

    from orni.episode import Episode, run_scenario
    res = run_scenario("default")                     # orni.results.RunResult
    res = Episode(resolve_run("default", aircraft_overrides={"sim.trim_mode": "frequency"})).run()

Think of Drake's ``Simulator`` over its systems: the three sides are built from the spec exactly as
the plant, mrac and pilot nodes build them (``PlantSpec.episode``, ``ControllerSpec.build``,
``PilotSpec.build``), and each control step k (t_k = k dt) is

  1. the failures due at t_k are applied (they act from the next physics step);
  2. the controller reads state k as the mrac node reconstructs it from the State message
     (every value through its ROS field and back: the same floating-point operations as the ROS
     round trip) and the pilot's q_cmd(t_k);
  3. the sample is recorded (``SERIES_UNITS``);
  4. the command passes the plant's gate (a command outside the actuator limits, NaN or inf is
     rejected, counted in ``meta["commands_rejected"]``, and the last valid one held, as the plant
     node does) and the plant flies one control step.

The loop is ONE compiled kernel: :func:`run_scenario` and :meth:`Episode.run` are one lane of the
lane engine (``orni.lanes``), which also runs campaigns and sweeps N lanes per call.

Samples t_0 .. t_N (N = duration / dt); the last sample's controller values are computed but not
applied.  A divergence (``orni_sim.scenario.DIVERGENCE_LIMITS``) records the departed state and
stops; the rest of the series stays NaN.  Determinism: no randomness, fixed operation order; a
lockstep SIL run gives the same numbers bit for bit (tests/test_sil_equivalence.py).
"""
from __future__ import annotations

from orni.lanes import run_lane
from orni.results import RunResult
from orni.runspec import RunSpec, resolve_run


class Episode:
    """A RunSpec ready to run (:meth:`run`: one lane of ``orni.lanes``).

    ``plant_side``, ``plant``, ``controller`` and ``pilot`` are the objects the plant, mrac and pilot
    nodes build from the spec (built on first use; for tools that step them by hand).
    """

    def __init__(self, spec: RunSpec, aircraft=None, *, backend: "str | None" = None):
        self.spec = spec
        if spec.plant.aircraft_overrides != spec.controller.aircraft_overrides or \
                spec.plant.aircraft_source != spec.controller.aircraft_source:
            raise ValueError("run spec: the plant and the controller name different aircraft")
        self.aircraft = aircraft or spec.plant.aircraft()
        self.backend = backend
        self._parts = None

    def _build(self):
        if self._parts is None:
            ps = self.spec.plant.episode(self.spec.plant.build_plant(self.aircraft))
            self._parts = (ps, self.spec.controller.build(self.aircraft), self.spec.pilot.build())
        return self._parts

    @property
    def plant_side(self):
        return self._build()[0]

    @property
    def plant(self):
        return self._build()[0].plant

    @property
    def controller(self):
        return self._build()[1]

    @property
    def pilot(self):
        return self._build()[2]

    def run(self) -> RunResult:
        return run_lane(self.spec, aircraft=self.aircraft, backend=self.backend)


def run_scenario(scenario, **overrides) -> RunResult:
    """Resolve a scenario (name, path or Scenario; ``overrides``: see ``resolve_run``) and run it (one lane)."""
    return run_lane(resolve_run(scenario, **overrides))
