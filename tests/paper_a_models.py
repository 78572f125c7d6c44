"""Paper A's two models and its quadratic index from the parameter table, for the tests of the
structural solvers (test_optimal.py, test_optimal_quadratic.py)."""

from servo_cli.papers.gorczyca.mse import QuadraticIndex
from servo_cli.papers.gorczyca.params import A_MINUS, A_PLUS, PAPER_A, linear_coefficients
from servo_cli.papers.gorczyca.plants import LinearServo, NonlinearServo

P = {k: v.value for k, v in PAPER_A.items()}
X1F = P["x1f"]
INDEX = QuadraticIndex(X1F, q1=P["q1"], q2=P["q2"], R=P["R"])  # Eq. (10), Sec. 3.5, paper A


def linear_model() -> LinearServo:
    """The linear model, Eqs. (2)-(3), from the printed Ts, n, Ks and vmax."""
    a, b = linear_coefficients(P["Ts"], P["n"], P["Ks"], P["vmax"])
    return LinearServo(a=a, b=b)


def nonlinear_model(**changes: float) -> NonlinearServo:
    """The nonlinear model, Eqs. (15)-(16) with the corrected Table 1, with ``changes``."""
    kw = {"c": P["c"], "alpha": P["alpha"], "a_minus": A_MINUS, "a_plus": A_PLUS} | changes
    return NonlinearServo(**kw)
