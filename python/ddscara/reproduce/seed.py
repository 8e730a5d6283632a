"""The seed's figures (Liu et al., IEEE Access 2024): every number of the paper the report uses,
task or reference, with the table, figure or section it comes from. Nothing else in
:mod:`ddscara.reproduce` writes a figure of the paper; the prose formats them from here."""
from __future__ import annotations

from typing import Any

#: The table: name -> a figure, a tuple of figures, or a table keyed by (method, structure or tm)
#: (heterogeneous by nature, hence Any).
SEED: dict[str, Any] = {
    # Figs. 3-4: θ1 held at 0 while θ2 moves 0 -> 90° in 400 ms; reduction ratios compared
    "coupling_tm": 0.4,  # [s]
    "coupling_theta2_deg": (0.0, 90.0),  # [deg] start, end
    "coupling_ratios": (1.0, 20.0, 100.0),
    # Table 2 (A -> B in 400 ms), copper loss by eq. (29) [J]: (axis 0, axis 1, total)
    "table2": {
        ("S-curve", "DDSCARA"): (5.1, 2.3, 7.4),
        ("S-curve", "Reducer"): (7.3, 3.6, 10.9),
        ("DCM", "DDSCARA"): (3.5, 0.4, 3.9),
        ("DCM", "Reducer"): (4.7, 2.4, 7.1),
    },
    "table2_A": (0.18, 0.10),  # [m]
    "table2_B": (0.275, 0.27),  # [m]
    "table2_tm": 0.4,  # [s]
    # Fig. 13 / Section V-B: resonances [Hz] of axis 0 at θ2 = 47°, phase margin with filters [deg]
    "bode_theta2_deg": 47.0,
    "bode_resonances_hz": (20.0, 73.7, 271.7),
    "bode_phase_margin_deg": 35.0,
    # Section V-B: after filtering the resonances lie below -20 dB, everything above 300 Hz below -10 dB
    "bode_filtered_peak_db": -20.0,
    "bode_high_frequency_hz": 300.0,
    "bode_high_frequency_db": -10.0,
    # Fig. 14: DFF reduces the position error about ten times
    "dff_error_ratio": 10.0,
    # Table 6: MAE [deg] per axis at tm = 0.3 / 0.4 s; percentage decrease with the DCM
    "table6": {
        ("S-curve", 0.3): (0.034, 0.0631),
        ("S-curve", 0.4): (0.0145, 0.0222),
        ("DCM", 0.3): (0.0162, 0.0203),
        ("DCM", 0.4): (0.0112, 0.0145),
    },
    "table6_decrease_pct": {0.3: (52.4, 67.8), 0.4: (22.8, 34.7)},
    # Fig. 20 / abstract: power loss reduction by the DCM at tm = 0.3 s [%]
    "fig20_loss_reduction_pct": {0.3: 50.3},
    # Figs. 16-18 show the square task at these motion times, Fig. 19 its paths at this one [s]
    "square_figure_tm": (0.3, 0.4),
    "fig19_tm": 0.4,
    # Table 5
    "alpha": 0.2,
    "beta": 0.2,
    "square_tm": (0.3, 0.35, 0.4, 0.45),
    "square_rest": 0.1,
}


def seed_saving_pct(structure: str) -> float:
    """The DCM's saving over the S-curve on the A -> B move of Table 2 [%], from the seed's totals."""
    dcm, scurve = SEED["table2"][("DCM", structure)][2], SEED["table2"][("S-curve", structure)][2]
    return -100.0 * (dcm - scurve) / scurve
