"""The source paper's published numbers (Tables 1-6 and the non-optimal run).

Transcribed from the source paper, *Comparison of different criterions for
parameter optimization of variable-structure robot controllers*; used by the
study report to put the paper's value beside ours. Gains per loop are lists
over loops 1-3; tables with one column per criterion are dicts keyed by
criterion.
"""

from pinvsc.sim.acceptance import DEMAND_MM

# The paper's tracking demand on the tool tip, e_wmax [mm]: the toolkit's default demand,
# defined once in pinvsc.sim.acceptance.DEMAND_MM.
EW_MAX_DEMAND_MM = DEMAND_MM

# The non-optimal run (all loops K_sigma 0.01, lambda 13.74, gamma 3.837, delta 0.05). Its e_wmax is
# not printed as such ("below 0.5 mm"), but Tables 1-2 imply it: their column 3 tunes loop 3 only (the
# tool roll, which by eq. (15) cannot move the tool tip) with loops 1-2 at the non-optimal gains, so
# column 3's e_wmax is the non-optimal run's (docs/paper-arm.md, "The column-3 argument").
NONOPTIMAL = {
    "gains": {"k_sigma": 0.01, "lam": 13.74, "gamma": 3.837, "delta": 0.05},
    "sat": {"ew_max_mm_below": EW_MAX_DEMAND_MM, "ew_max_mm": 0.0965, "energy_J": 19.023},
    "sign": {"ew_max_mm": 0.1274, "energy_J": 51.193},
}

# Tables 1-2: joint space, IAE of e_i, one column per loop.
TABLE1 = {"lam": [15.4024, 147.4361, 132.6746], "gamma": [3.6138, 4.8345, 5.1387],
          "ew_max_mm": [1.1751, 1.2585, 0.1274], "energy_J": [46.4826, 144.8735, 142.6051]}
TABLE2 = {"lam": [29.8902, 91.3362, 106.9139], "gamma": [8.3484, 4.0554, 4.706],
          "ew_max_mm": [0.5744, 0.8898, 0.0965], "energy_J": [39.5277, 55.6186, 96.9626]}

# Tables 3-4: tool space, shared gains, one column per criterion.
TABLE3 = {
    "IAE": {"lam": 48.993, "gamma": 5.3971, "ew_max_mm": 0.082424, "energy_J": 136.0034},
    "ISE": {"lam": 47.0721, "gamma": 5.5054, "ew_max_mm": 0.080636, "energy_J": 138.9721},
    "ITAE": {"lam": 50.4704, "gamma": 5.3732, "ew_max_mm": 0.091166, "energy_J": 136.1722},
    "ITSE": {"lam": 46.2262, "gamma": 5.6514, "ew_max_mm": 0.085878, "energy_J": 143.831},
}
TABLE4 = {
    "IAE": {"lam": 29.0307, "gamma": 4.3996, "ew_max_mm": 0.026881, "energy_J": 19.9519},
    "ISE": {"lam": 32.4718, "gamma": 3.9797, "ew_max_mm": 0.026499, "energy_J": 19.5967},
    "ITAE": {"lam": 32.21, "gamma": 3.982, "ew_max_mm": 0.026785, "energy_J": 19.5869},
    "ITSE": {"lam": 32.7121, "gamma": 3.9786, "ew_max_mm": 0.026228, "energy_J": 19.6103},
}

# Tables 5-6: loops 1-2 in tool space, loop 3 in joint space, per loop.
TABLE5 = {
    "IAE": {"lam": [14.0, 14.52, 132.7], "gamma": [3.58, 3.97, 5.14], "ew_max_mm": 0.45511, "energy_J": 76.9314},
    "ISE": {"lam": [60.14, 50.65, 132.7], "gamma": [3.54, 7.31, 5.14], "ew_max_mm": 0.11246, "energy_J": 131.305},
    "ITAE": {"lam": [13.69, 14.8, 132.7], "gamma": [3.57, 3.97, 5.14], "ew_max_mm": 0.4673, "energy_J": 76.8028},
    "ITSE": {"lam": [47.1, 52.4, 132.7], "gamma": [3.48, 5.48, 5.14], "ew_max_mm": 0.092758, "energy_J": 112.0699},
}
TABLE6 = {
    "IAE": {"lam": [20.8, 30.1, 106.9], "gamma": [6.29, 4.01, 4.71], "ew_max_mm": 0.028011, "energy_J": 43.13234},
    "ISE": {"lam": [16.5, 29.64, 106.9], "gamma": [8.13, 4.23, 4.71], "ew_max_mm": 0.02757, "energy_J": 43.9862},
    "ITAE": {"lam": [24.13, 31.75, 106.9], "gamma": [5.36, 3.99, 4.71], "ew_max_mm": 0.027014, "energy_J": 43.1381},
    "ITSE": {"lam": [17.1, 19.5, 106.9], "gamma": [7.79, 7.04, 4.4], "ew_max_mm": 0.030728, "energy_J": 66.6271},
}
