"""Paper B's parameter table in SI units, each value with its source, and what follows from it.

Paper B: Mirsalim, Mansuri, "Modeling and Adaptive Control of a Permanent Magnet DC Motor with
Nonlinear Load Using Feedback Linearization". Its Appendix prints the MicroMo 3540 datasheet in
mixed units (oz-in, RPM, mV/RPM); the table below holds them converted to SI, the source string
quoting the printed value. The paper gives no arm mass or length, sampling period, pulse period,
noise polynomial, design poles or estimator start: those entries are marked "chosen" with the
reason. Derived quantities (J, alpha, beta, gamma, mu) are computed by ``design_coefficients`` so
that an override of a primary value (``--set params.m=...``) propagates.

Experiments read the table through ``nominal()`` (a plain name-to-value dict) and override entries
by name; every function below takes such a mapping ``p``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType

from servo_cli.kinds.registry import Param

OZ_IN = 0.27801385095 * 0.0254
"""One ounce-force inch in N m (1 ozf = 0.27801385095 N, 1 in = 0.0254 m): 7.0615518e-3."""

RPM = 2.0 * math.pi / 60.0
"""One revolution per minute in rad/s."""

G_STANDARD = 9.80665
"""Standard gravity [m/s^2] (CGPM 1901)."""

_DS = "datasheet (paper B, Appendix)"

PAPER_B: MappingProxyType[str, Param] = MappingProxyType(
    {
        # --- the MicroMo 3540 datasheet of the Appendix, converted to SI -------------------------
        "Ra": Param(1.10, "ohm", f"{_DS}: armature resistance 1.10 ohm +-12 %"),
        "P_max": Param(8.18, "W", f"{_DS}: max. power output 8.18 W"),
        "omega_nl": Param(5500.0 * RPM, "rad/s", f"{_DS}: no-load speed 5500 RPM +-12 %"),
        "I_nl": Param(0.210, "A", f"{_DS}: no-load current 210 mA +-50 %"),
        "T_f": Param(0.30 * OZ_IN, "N m", f"{_DS}: friction torque 0.30 oz-in (at no-load speed)"),
        "T_stall": Param(7.44 * OZ_IN, "N m", f"{_DS}: stall torque 7.44 oz-in"),
        "Kv": Param(953.0 * RPM, "rad/(V s)", f"{_DS}: velocity constant 953 RPM/V"),
        "Kb": Param(1.049e-3 / RPM, "V s/rad", f"{_DS}: back-EMF constant 1.049 mV/RPM"),
        "Ka": Param(1.42 * OZ_IN, "N m/A", f"{_DS}: torque constant 1.42 oz-in/A"),
        "La": Param(0.10e-3, "H", f"{_DS}: armature inductance 0.10 mH"),
        "tau_m": Param(30e-3, "s", f"{_DS}: mechanical time constant 30 ms"),
        "Jm": Param(3.32e-4 * OZ_IN, "kg m^2", f"{_DS}: armature inertia 3.32e-4 oz-in s^2"),
        "eta_max": Param(0.64, "-", f"{_DS}: max. efficiency 64 %"),
        # --- from the paper's text ---------------------------------------------------------------
        "V_s": Param(
            6.0,
            "V",
            "paper B, Secs. 6-7: 'a six-volt dc motor'; the supply, hence the saturation |Va| <= "
            "V_s. Confirmed by the datasheet: P_max = V_s^2 / (4 Ra) = 8.18 W",
        ),
        "pulse_amplitude": Param(
            math.pi / 2.0, "rad", "paper B, Sec. 6: periodic pulse between -90 and +90 degrees"
        ),
        "g": Param(G_STANDARD, "m/s^2", "standard gravity; Eq. (13), paper B, gives g no value"),
        # --- derived from the datasheet ----------------------------------------------------------
        "B": Param(
            0.30 * OZ_IN / (5500.0 * RPM),
            "N m s/rad",
            "equation: B = T_f / omega_nl, the datasheet's friction torque at no-load speed taken "
            "as viscous (Eq. 1a has only viscous friction): B omega_nl = T_f = Ka I_nl (to 0.6 %)",
        ),
        # --- chosen: the paper gives none of these -----------------------------------------------
        "m": Param(
            0.020,
            "kg",
            "chosen: point mass at the end of the bar (Fig. 1). With l = 0.05 m the largest "
            "gravity torque m g l = 9.8 mN m is 19 % of the stall torque (margin 5.4); holding "
            "it at +-90 deg takes 0.98 A and 1.08 V, 18 % of V_s",
        ),
        "l": Param(0.050, "m", "chosen: arm length (Fig. 1), see m; adds m l^2 = 21 Jm of inertia"),
        "Delta": Param(
            0.01,
            "s",
            "chosen: sampling period. omega_c Delta = 0.1 for the 10 rad/s closed loop (Astrom & "
            "Wittenmark's rule of thumb 0.1-0.6); 110 mu, so the design model (mu = 0) holds",
        ),
        "pulse_period": Param(
            4.0,
            "s",
            "chosen: period of the reference pulse; 2 s at each level, over three times the "
            "0.58 s 2 %-settling time of the designed double pole at 10 rad/s",
        ),
        "omega_c": Param(
            10.0,
            "rad/s",
            "chosen: noise polynomial of Eq. (34), C(q) = (q - exp(-omega_c Delta))^2; it sets "
            "the minimum-variance loop's poles (Eq. 38). At 10 rad/s the feedback part of the "
            "law stays within V_s on a 180 deg step; only Eq. (40)'s feed-forward saturates",
        ),
        "omega_m": Param(
            10.0,
            "rad/s",
            "chosen: pole-placement model A_m(q), a double pole at exp(-omega_m Delta), the same "
            "as C so that both self-tuners have the same feedback poles",
        ),
        "p_o": Param(
            0.0,
            "-",
            "chosen: pole-placement observer polynomial A_o(q) = q - p_o; 0 is the minimal "
            "design of Astrom & Wittenmark (A_o = q, deadbeat observer), which with A_m = C gives "
            "both self-tuners the same closed-loop characteristic polynomial",
        ),
        "P0": Param(
            1.0e3,
            "-",
            "chosen: RLS initial covariance P_0 = P0 I (Eq. 29), large against the squared "
            "parameters (< 4): on exact data all six are within 1 % after 26-72 samples",
        ),
        "lam": Param(1.0, "-", "chosen: RLS forgetting factor; 1 (none), the paper mentions none"),
    }
)
"""Paper B's parameter table."""


def nominal() -> dict[str, float]:
    """Return the table as a plain name-to-value dict (the form every function here takes)."""
    return {k: v.value for k, v in PAPER_B.items()}


@dataclass(frozen=True)
class DesignCoefficients:
    """Coefficients of the models, Eqs. (3) and (12), paper B.

    Attributes
    ----------
    J : float
        Total inertia J = Jm + m l^2 [kg m^2]: the rotor plus the point mass of Fig. 1.
    alpha : float
        alpha = -(B + Ka Kb / Ra) / J [1/s] (Eq. 12).
    beta : float
        beta = Ka / (J Ra) [rad/(V s^2)] (Eq. 12).
    gamma : float
        gamma = -1 / J [1/(kg m^2)] (Eq. 12).
    mu : float
        mu = La / Ra [s], the small parameter of Eq. (3).
    mgl : float
        Largest gravity torque m g l [N m] (Eq. 13).
    """

    J: float
    alpha: float
    beta: float
    gamma: float
    mu: float
    mgl: float


def design_coefficients(p: Mapping[str, float]) -> DesignCoefficients:
    """Return J, alpha, beta, gamma, mu and m g l of Eqs. (3), (12), (13), paper B.

    ``J`` includes the point mass: Eq. (1a) balances the torque on everything that turns, and a
    point mass m at radius l adds m l^2 to the rotor's Jm (the paper's J is not otherwise defined).
    """
    J = p["Jm"] + p["m"] * p["l"] ** 2
    return DesignCoefficients(
        J=J,
        alpha=-(p["B"] + p["Ka"] * p["Kb"] / p["Ra"]) / J,
        beta=p["Ka"] / (J * p["Ra"]),
        gamma=-1.0 / J,
        mu=p["La"] / p["Ra"],
        mgl=p["m"] * p["g"] * p["l"],
    )


@dataclass(frozen=True)
class ConsistencyCheck:
    """One datasheet entry recomputed from the others.

    Attributes
    ----------
    quantity : str
        What is checked.
    printed : float
        The datasheet's value (SI).
    computed : float
        The value recomputed from other entries (SI).
    formula : str
        How ``computed`` is obtained.
    """

    quantity: str
    printed: float
    computed: float
    formula: str

    @property
    def rel_dev(self) -> float:
        """Relative deviation (computed - printed) / printed."""
        return (self.computed - self.printed) / self.printed


def datasheet_consistency(p: Mapping[str, float]) -> list[ConsistencyCheck]:
    """Recompute datasheet entries from the others (the Appendix of paper B, in SI units).

    The motor law behind every check is the steady state of Eq. (1) with the friction torque T_f:
    Ka I = T_f + T_load and Ra I = V_s - Kb omega.

    Returns
    -------
    list of ConsistencyCheck
        Back-EMF constant from the velocity constant (1 / Kv); torque constant against the back-EMF
        constant (SI: Ka = Kb); friction torque from the no-load current (Ka I_nl); no-load speed
        (V_s - Ra I_nl) / Kb; stall torque Ka V_s / Ra - T_f; mechanical time constant
        J Ra / (Ka Kb) with the rotor inertia; maximum power output, first friction-free
        V_s^2 / (4 Ra), then with friction (T_stall omega_nl / 4); maximum efficiency
        (1 - sqrt(I_nl Ra / V_s))^2.
    """
    Ra, Ka, Kb, V = p["Ra"], p["Ka"], p["Kb"], p["V_s"]
    return [
        ConsistencyCheck("Kb", Kb, 1.0 / p["Kv"], "1 / Kv"),
        ConsistencyCheck("Ka", Ka, Kb, "Kb (equal in SI units)"),
        ConsistencyCheck("T_f", p["T_f"], Ka * p["I_nl"], "Ka I_nl"),
        ConsistencyCheck(
            "omega_nl", p["omega_nl"], (V - Ra * p["I_nl"]) / Kb, "(V_s - Ra I_nl)/Kb"
        ),
        ConsistencyCheck("T_stall", p["T_stall"], Ka * V / Ra - p["T_f"], "Ka V_s / Ra - T_f"),
        ConsistencyCheck("tau_m", p["tau_m"], p["Jm"] * Ra / (Ka * Kb), "Jm Ra / (Ka Kb)"),
        ConsistencyCheck("P_max", p["P_max"], V**2 / (4.0 * Ra), "V_s^2 / (4 Ra), no friction"),
        ConsistencyCheck(
            "P_max (friction)",
            p["P_max"],
            p["T_stall"] * p["omega_nl"] / 4.0,
            "T_stall omega_nl / 4",
        ),
        ConsistencyCheck(
            "eta_max",
            p["eta_max"],
            (1.0 - math.sqrt(p["I_nl"] * Ra / V)) ** 2,
            "(1 - sqrt(I_nl Ra / V_s))^2",
        ),
    ]


def inconsistent(checks: list[ConsistencyCheck], rel_tol: float = 0.02) -> list[ConsistencyCheck]:
    """Return the checks whose relative deviation exceeds ``rel_tol`` (2 %: the printed digits)."""
    return [c for c in checks if abs(c.rel_dev) > rel_tol]
