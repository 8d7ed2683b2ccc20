"""The paper's Tables 1-3 as printed (paper: docs/controllers.md), beside our numbers.

Its "joint J_i error (m)" columns are the three task coordinates (x, y, phi) of the
end effector; its torques (6-26 N m) cannot belong to a 0.5 kg arm whose gravity
torque is about 0.4 N m (docs/controllers.md), so they are shown, not matched.
"""

from __future__ import annotations

# per second t = 1..10: (coordinate 1, 2, 3) for RV and RVS
TABLE1_ERROR = {
    "rv": [(0.0022, 0.0032, 0.0097), (0.0036, 0.0047, 0.0060), (0.0074, 0.0065, 0.0001),
           (0.0019, 0.0043, 0.0012), (0.0029, 0.0055, 0.0003), (0.0015, 0.0026, 0.0033),
           (0.0024, 0.0019, 0.0040), (0.0029, 0.0032, 0.0021), (0.0026, 0.0019, 0.0033),
           (0.0023, 0.0015, 0.0030)],
    "rvs": [(0.0009, 0.0162, 0.0082), (0.0001, 0.0083, 0.0071), (0.0034, 0.0013, 0.0123),
            (0.0060, 0.0079, 0.0080), (0.0057, 0.0050, 0.0093), (0.0051, 0.0063, 0.0048),
            (0.0041, 0.0024, 0.0051), (0.0033, 0.0042, 0.0035), (0.0027, 0.0021, 0.0031),
            (0.0022, 0.0026, 0.0025)],
}
TABLE2_TORQUE = {
    "rv": [(5.9505, 1.7677, 12.8865), (13.0881, 11.4314, 8.3887), (8.3696, 4.7097, 2.5466),
           (15.6813, 11.7913, 5.9808), (8.0329, 4.3110, 1.3772), (16.0058, 11.8793, 8.7560),
           (7.8270, 4.2566, 3.4649), (16.2033, 12.6296, 9.1256), (7.7353, 4.7384, 2.4216),
           (16.8000, 12.8082, 7.1881)],
    "rvs": [(1.4239, 2.9183, 11.3871), (19.0142, 13.0799, 20.7942), (8.3298, 6.3640, 15.1397),
            (14.7987, 13.3904, 16.7264), (8.0155, 6.9169, 10.0878), (15.7422, 13.3994, 22.0056),
            (8.9515, 6.5996, 4.7816), (16.2766, 13.6186, 26.4928), (8.3865, 7.0572, 4.1001),
            (17.2417, 9.5049, 25.8490)],
}
TABLE3_AVERAGE = {
    "rv": {"error": (0.0030, 0.0035, 0.0033), "torque": (11.5694, 8.0323, 6.2136)},
    "rvs": {"error": (0.0033, 0.0056, 0.0064), "torque": (11.8181, 9.2849, 15.7364)},
}


def applies(robot: str, controller: str, scenario: str) -> bool:
    """The paper's numbers belong to the planar3 arm, RV or RVS, paper scenario only."""
    return robot == "planar3" and controller in TABLE1_ERROR and scenario == "paper"
