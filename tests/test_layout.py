"""orni_sim.base.layout: offsets from one field table, constants for the kernels, packing by name."""
import numpy as np
import pytest

from orni_sim.base.layout import Block, F, Layout


def _cp():
    pi = Layout("pi", [F("kp", unit="1/s"), F("ki", unit="1/s^2"), F("anti_windup", kind="flag")])
    return Layout("cp", [F("dt", unit="s"), Block("pi", pi), F("inv", 3), F("mode", kind="code")])


def test_offsets_constants_and_sizes():
    cp = _cp()
    assert cp.size == 1 + 3 + 3 + 1
    assert [s.path for s in cp.slots()] == ["dt", "pi.kp", "pi.ki", "pi.anti_windup", "inv", "mode"]
    assert cp.offset("pi") == 1 and cp.offset("pi.ki") == 2 and cp.offset("inv") == 4 and cp.offset("mode") == 7
    ns = {}
    c = cp.export(ns, "CP_")
    assert ns == c and c["CP_DT"] == 0 and c["CP_PI"] == 1 and c["CP_PI_KP"] == 1 and c["CP_PI_ANTI_WINDUP"] == 3
    assert c["CP_INV"] == 4 and c["N_CP"] == 8
    with pytest.raises(ValueError, match="already bound"):
        cp.export({"CP_DT": 5}, "CP_")


def test_pack_unpack_by_name_and_a_swap_moves_the_values_with_the_names():
    cp = _cp()
    vals = {"dt": 0.005, "pi.kp": 10.4, "pi.ki": 33.3, "pi.anti_windup": True, "inv": (1.0, 2.0, 3.0), "mode": 2}
    a = cp.pack(vals)
    assert a.tolist() == [0.005, 10.4, 33.3, 1.0, 1.0, 2.0, 3.0, 2.0]
    back = cp.unpack(a)
    assert back == {"dt": 0.005, "pi.kp": 10.4, "pi.ki": 33.3, "pi.anti_windup": True, "inv": (1.0, 2.0, 3.0),
                    "mode": 2}
    # the same table with two fields swapped: the array changes, the names still find their values
    pi2 = Layout("pi", [F("ki"), F("kp"), F("anti_windup", kind="flag")])
    cp2 = Layout("cp", [F("dt"), Block("pi", pi2), F("inv", 3), F("mode", kind="code")])
    b = cp2.pack(vals)
    assert b.tolist() != a.tolist() and cp2.unpack(b) == back
    with pytest.raises(KeyError, match="no value for 'pi.ki'"):
        cp.pack({k: v for k, v in vals.items() if k != "pi.ki"})
    with pytest.raises(KeyError, match="unknown fields"):
        cp.pack({**vals, "bogus": 1.0})


def test_bad_tables_are_refused():
    with pytest.raises(ValueError, match="duplicate"):
        Layout("x", [F("a"), F("a")])
    with pytest.raises(ValueError, match="identifier"):
        F("a b")
    with pytest.raises(ValueError, match="kind"):
        F("a", kind="text")
    assert Layout("x", [F("a"), F("b", 4)]).unpack(np.arange(5.0))["b"] == (1.0, 2.0, 3.0, 4.0)
