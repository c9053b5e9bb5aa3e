"""Independent test oracles of the flight model -- used by tests (and benchmarks) only, never by the package.

The implementation is ``orni_sim/orni_sim/model/kernels/`` (numba-compiled, or the same code as plain
Python).  These are separate transcriptions of the same physics, written in another form, so that an
error in the kernels shows up as a disagreement:

* ``multibody.py``: the 3-body Newton-Euler equations in their general 6x6 numpy form (``np.linalg.solve``),
  momenta and the inverse's pitch inertia terms (``np.linalg.inv``) -- against the kernels' scalar Schur
  complement (tests/test_model_dynamics.py, tests/test_control_inverse.py);
* ``appendix_a_plain.py``: the thesis's Appendix A ``Lift_wing_mov``, statement by statement over the
  section arrays, no precomputation -- against the kernels' strip loop (tests/test_model_wing.py); also the
  speed baseline of benchmarks/bench_model.py.
"""
