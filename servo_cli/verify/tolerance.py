"""Cross-machine tolerances, measured: how far each number moves when the arithmetic moves.

On the machine that wrote ``results/`` the runs are deterministic and ``servo check`` holds every
number to relative 1e-9 (``servo_cli.verify.drift``). Another machine may round differently where
the code goes through libraries that pick their kernels per CPU (LAPACK and BLAS in the solvers and
some analyses; the simulations do not: ``servo_cli.numerics.portable``). How much that can move a
number depends on the number: a closed form moves by an ulp, a mean over a quantised closed loop can
move by a percent (an ulp flips an encoder count, which changes the run). So each experiment's
tolerances are measured:

* ``trials`` perturbation runs in this process, each with every nonzero parameter of the spec's
  paper moved by one ulp up or down (signs drawn from ``SeedSequence(trial)``): an input that
  differs in its last bit, as another machine's rounding would make it;
* one run per arithmetic environment this machine can select (``environments``: numpy's SIMD
  levels, OpenBLAS kernel sets, glibc without FMA, numba's generic x86-64 target), in a
  subprocess, whose files are compared byte for byte with this process's.

A metric's spread is the largest deviation from the nominal run over all of them; its
cross-machine tolerance is ``FACTOR`` times that spread, and never less than the same-machine
bound. The table is stored as ``results/tolerance/EXP.json`` with the SHA-256 of the
``metrics.csv`` it was measured around, so a stale table is recognised.
"""

from __future__ import annotations

import json
import math
import os
import re
import subprocess
import sys
import tempfile
from collections.abc import Callable, Mapping
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from servo_cli.errors import ServoError
from servo_cli.record.files import atomic_write, sha256

RTOL = 1e-9
"""Relative drift allowed on the machine that wrote the results: the CSV files keep ten
significant digits, and rounding the last one moves a value by at most 5e-10 relative."""

ATOL = 1e-11
"""Absolute drift allowed: residuals and errors of converged solvers sit at 1e-13 to 1e-12."""


def allowed(committed: float, now: float) -> float:
    """Return the drift allowed between a committed number and a fresh one."""
    return RTOL * max(abs(committed), abs(now)) + ATOL


FACTOR = 4.0
"""Cross-machine tolerance = FACTOR x the largest deviation seen in the trials."""

TRIALS = 12
"""Default number of one-ulp perturbation trials per experiment."""

FOLDER = "tolerance"
"""Where the tables live under the results root: ``results/tolerance/EXP.json``."""


@dataclass(frozen=True)
class Tolerances:
    """The measured cross-machine tolerances of one experiment.

    Attributes
    ----------
    experiment : str
        Experiment id.
    metrics_sha256 : str
        SHA-256 of the ``metrics.csv`` the trials were measured around.
    machine : str
        Fingerprint id of the machine that measured them (``servo_cli.record.machine``).
    factor : float
        ``FACTOR`` at the time.
    trials : list of str
        What each trial changed, and for the environments whether the files came out byte
        for byte the same.
    spread : dict of str to float
        Largest |deviation| of each metric (``reported.Q`` for a reported row's value).
    allowed : dict of str to float
        The tolerance: max(factor x spread, the same-machine bound).
    statuses : dict of str to list of str
        Reported rows whose status was not the same in every trial: the statuses seen.
    """

    experiment: str
    metrics_sha256: str
    machine: str
    factor: float
    trials: list[str] = field(default_factory=list)
    spread: dict[str, float] = field(default_factory=dict)
    allowed: dict[str, float] = field(default_factory=dict)
    statuses: dict[str, list[str]] = field(default_factory=dict)


def path_of(results_root: Path, exp_id: str) -> Path:
    """Return the file of an experiment's tolerances under a results root."""
    return results_root / FOLDER / f"{exp_id}.json"


def read(path: Path) -> Tolerances | None:
    """Read a tolerance table; None if there is none or it is not one."""
    try:
        data = json.loads(path.read_text())
        return Tolerances(**data)
    except (OSError, ValueError, TypeError):
        return None


def write(tol: Tolerances, path: Path) -> None:
    """Write a tolerance table atomically (JSON; infinite spreads as ``Infinity``)."""
    text = json.dumps(asdict(tol), indent=1, sort_keys=True)
    atomic_write(path, lambda p: p.write_text(text + "\n"))


def current_for(tol: Tolerances | None, metrics_csv: Path) -> bool:
    """Whether ``tol`` was measured around exactly this ``metrics.csv``."""
    try:
        return tol is not None and tol.metrics_sha256 == sha256(metrics_csv)
    except OSError:
        return False


def floor(value: float) -> float:
    """The least tolerance of a number of committed value ``value``: the same-machine bound
    ``allowed(value, value)``, or 0 for a value that is not finite (it may not move at all)."""
    return allowed(value, value) if math.isfinite(value) else 0.0


def committed_values(folder: Path) -> dict[str, float]:
    """The numbers a table holds to their tolerances: every metric of ``folder/metrics.csv``
    and, as ``reported.Q``, every reproduced value of ``folder/comparison.csv``."""
    reported = _reported(folder)["reproduced"].astype(float)
    return {**_metrics(folder).to_dict(), **{f"reported.{q}": v for q, v in reported.items()}}


def underived(tol: Tolerances, committed: Path) -> list[str]:
    """Name what in ``tol`` is not as ``measure`` derives it from its spreads: the factor must
    be ``FACTOR``, and each ``allowed`` of a number of ``committed`` (``committed_values``)
    exactly max(``FACTOR`` x its spread, ``floor`` of its committed value). Empty for a table
    as measured. (A number without a tolerance is held to ``floor`` by
    ``servo_cli.verify.drift``.)"""
    values = committed_values(committed)
    bad = [] if tol.factor == FACTOR else [f"factor {tol.factor:g} (not {FACTOR:g})"]
    for name, limit in sorted(tol.allowed.items()):
        if name not in values:
            continue  # no number of that name: the tolerance holds nothing
        spread = tol.spread.get(name, math.nan)  # none recorded: nothing to derive it from
        derived = math.nan if math.isnan(spread) else max(FACTOR * spread, floor(values[name]))
        if limit != derived:
            bad.append(f"{name} (allowed {limit:.3g}, its spread gives {derived:.3g})")
    return bad


def verified(path: Path, committed: Path) -> Tolerances | None:
    """Read the table ``path`` of the results ``committed``: None if there is none or it was
    measured around another ``metrics.csv``; the table if it is as measured.

    Raises
    ------
    ServoError
        The table is current but an ``allowed`` value (or the factor) is not derived from its
        spreads (``underived``): edited by hand, say, to loosen it.
    """
    tol = read(path)
    if not current_for(tol, committed / "metrics.csv"):
        return None
    assert tol is not None  # current_for
    bad = underived(tol, committed)
    if bad:
        shown = ", ".join(bad[:3]) + (f" and {len(bad) - 3} more" if len(bad) > 3 else "")
        raise ServoError(
            f"{path}: not as measured: {shown}; every allowed is max({FACTOR:g} x spread, "
            f"{RTOL:g} x |value| + {ATOL:g}); measure it again with `servo tolerance "
            f"{tol.experiment} --force`"
        )
    return tol


def perturbation(params: Mapping[str, float], trial: int) -> dict[str, float]:
    """Every nonzero parameter moved by one ulp, up or down by a draw of SeedSequence(trial)."""
    rng = np.random.default_rng(np.random.SeedSequence(trial))
    names = sorted(n for n, v in params.items() if v != 0.0 and math.isfinite(v))
    signs = rng.choice([-1.0, 1.0], size=len(names))
    return {
        n: float(np.nextafter(params[n], math.copysign(math.inf, s)))
        for n, s in zip(names, signs, strict=True)
    }


def environments() -> list[dict[str, str]]:
    """The arithmetic environments this machine can select, each as environment variables.

    Lower numpy SIMD levels (each dispatched feature switched off with those above it), an
    older OpenBLAS kernel set, glibc's math without FMA, numba's generic target, and all of
    them together (the arithmetic of an x86-64 CPU of 2008).
    """
    import importlib
    import platform

    if platform.machine() not in ("x86_64", "AMD64"):
        return []
    umath = importlib.import_module("numpy._core._multiarray_umath")
    found = [f for f in umath.__cpu_dispatch__ if umath.__cpu_features__.get(f)]
    envs: list[dict[str, str]] = []
    for i in range(len(found)):
        envs.append({"NPY_DISABLE_CPU_FEATURES": " ".join(found[i:])})
    envs.append({"OPENBLAS_CORETYPE": "Prescott"})
    if platform.libc_ver()[0] == "glibc":
        envs.append({"GLIBC_TUNABLES": "glibc.cpu.hwcaps=-AVX2,-FMA,-AVX"})
    envs.append({"NUMBA_CPU_NAME": "generic"})
    if found:
        envs.append({k: v for e in envs for k, v in e.items()} | envs[0])
    return envs


_SUBPROCESS = """
import sys
from datetime import UTC, datetime
from pathlib import Path
from servo_cli.record import outputs, runner
from servo_cli.spec.loading import load, spec_path
spec = load(spec_path(sys.argv[1]))
outputs.write(runner.run(spec), Path(sys.argv[2]), datetime.now(UTC), figures=False)
"""


def _csv_bytes(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(folder.glob("*.csv"))}


def _metrics(folder: Path) -> pd.Series:
    return pd.read_csv(folder / "metrics.csv").set_index("metric")["value"].astype(float)


def _reported(folder: Path) -> pd.DataFrame:
    return pd.read_csv(folder / "comparison.csv", keep_default_na=True).set_index("quantity")


def _deviation(a: float, b: float) -> float:
    """|a - b|, 0 for two NaN or two equal infinities, infinite when one side alone is NaN."""
    if math.isnan(a) or math.isnan(b):
        return 0.0 if math.isnan(a) and math.isnan(b) else math.inf
    if a == b:
        return 0.0
    return abs(a - b)


Trial = tuple[str, pd.Series, pd.DataFrame]
"""What a trial was, its metrics and its comparison with the paper (``measure``)."""


def _in_environment(exp_id: str, env: dict[str, str], what: str, out: Path, nominal: Path) -> Trial:
    """The experiment run in a fresh interpreter under ``env`` (the nominal one if it fails)."""
    proc = subprocess.run(
        [sys.executable, "-c", _SUBPROCESS, exp_id, str(out)],
        env={**os.environ, **env},
        capture_output=True,
        text=True,
        check=False,
    )
    if proc.returncode != 0:
        last = (proc.stderr.strip().splitlines() or ["?"])[-1]
        return (f"{what}: could not run ({last})", _metrics(nominal), _reported(nominal))
    same = _csv_bytes(out) == _csv_bytes(nominal)
    return (f"{what}: {'byte-identical' if same else 'differs'}", _metrics(out), _reported(out))


def _spread(
    m0: pd.Series, r0: pd.DataFrame, runs: list[Trial]
) -> tuple[dict[str, float], dict[str, set[str]]]:
    """The largest deviation of each value from the nominal run's, and each status seen."""
    spread = {name: 0.0 for name in m0.index}
    spread |= {f"reported.{q}": 0.0 for q in r0.index}
    seen: dict[str, set[str]] = {q: {str(r0.loc[q, "status"])} for q in r0.index}
    for _, m, r in runs:
        for name in m0.index:
            spread[name] = max(spread[name], _deviation(m0[name], m.get(name, math.nan)))
        for q in r0.index:
            key = f"reported.{q}"
            now = float(r.loc[q, "reproduced"]) if q in r.index else math.nan
            spread[key] = max(spread[key], _deviation(float(r0.loc[q, "reproduced"]), now))
            seen[q].add(str(r.loc[q, "status"]) if q in r.index else "absent")
    return spread, seen


def measure(
    exp_id: str,
    committed: Path,
    trials: int = TRIALS,
    envs: list[dict[str, str]] | None = None,
    on_step: Callable[[str], None] | None = None,
) -> Tolerances:
    """Measure an experiment's cross-machine tolerances around its committed results.

    Parameters
    ----------
    exp_id : str
        A shipped experiment.
    committed : pathlib.Path
        Its results folder (``results/EXP``); the nominal run must reproduce it.
    trials : int
        One-ulp perturbation trials.
    envs : list of dict, optional
        Arithmetic environments to rerun in (default: ``environments()``).

    Raises
    ------
    ServoError
        This code does not reproduce the committed results (run ``servo run`` first).
    """
    from datetime import UTC, datetime

    from servo_cli.record import outputs, runner
    from servo_cli.record.machine import fingerprint
    from servo_cli.spec.loading import load, spec_path

    step = on_step or (lambda _: None)
    envs = environments() if envs is None else envs
    spec = load(spec_path(exp_id))
    with tempfile.TemporaryDirectory(prefix="servo-tolerance-") as tmp:
        nominal = Path(tmp) / "nominal"
        step(f"{exp_id}: nominal run")
        outputs.write(runner.run(spec), nominal, datetime.now(UTC), figures=False)
        if _csv_bytes(nominal).get("metrics.csv") != (committed / "metrics.csv").read_bytes():
            raise ServoError(
                f"{exp_id}: this code does not reproduce {committed}/metrics.csv; run "
                f"`servo run {exp_id}` first, then measure its tolerances"
            )
        m0, r0 = _metrics(nominal), _reported(nominal)
        runs: list[Trial] = []
        params = spec.param_values()
        for trial in range(trials):
            step(f"{exp_id}: one-ulp trial {trial + 1} of {trials}")
            moved = perturbation(params, trial)
            variant = spec.model_copy(update={"params": {**spec.params, **moved}})
            out = Path(tmp) / f"trial{trial}"
            outputs.write(runner.run(variant), out, datetime.now(UTC), figures=False)
            label = f"one ulp: {len(moved)} parameters (SeedSequence({trial}))"
            runs.append((label, _metrics(out), _reported(out)))
        for i, env in enumerate(envs):
            what = " ".join(f"{k}={v!r}" for k, v in env.items())
            step(f"{exp_id}: {what}")
            runs.append(_in_environment(exp_id, env, what, Path(tmp) / f"env{i}", nominal))
    spread, seen = _spread(m0, r0, runs)
    nominal_values = {
        **m0.to_dict(),
        **{f"reported.{q}": r0.loc[q, "reproduced"] for q in r0.index},
    }
    limits = {
        name: max(FACTOR * dev, floor(float(nominal_values[name]))) for name, dev in spread.items()
    }
    return Tolerances(
        experiment=exp_id,
        metrics_sha256=sha256(committed / "metrics.csv"),
        machine=str(fingerprint()["id"]),
        factor=FACTOR,
        trials=[what for what, _, _ in runs],
        spread=spread,
        allowed=limits,
        statuses={q: sorted(s) for q, s in seen.items() if len(s) > 1},
    )


_NUMBER = re.compile(r"[-+]?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?")


def words(note: str) -> str:
    """A note with every number replaced by ``#``: what must agree across machines."""
    return _NUMBER.sub("#", note)
