"""``identify``: the model's parameters from logs, with their standard errors and a box.

Per log: the sensors' known offsets are undone (a floor quantiser's half count, a bias, a
delay of whole samples), q, theta, lambda and tau pass the same zero-phase low-pass filter
(Butterworth, forwards and backwards), q's and theta's rates are its central differences,
and the samples are thinned to four per filter period. The regressor
(:mod:`codegen.identification`) of each sample, restricted to the base parameters, is stacked
over every log, and weighted least squares solves it: a first, unweighted solve gives each
equation's residual spread, whose inverse weighs it in the second. The standard errors are
the weighted solve's covariance, made robust to the residuals' correlation in time
(Newey-West, over ``HAC_LAGS`` thinned samples).

Only base parameters are estimated: combinations of the unknowns that the equations can tell
apart. A parameter that is one of them alone (a stiffness, a motor inertia, a friction) is
identified; the others (a link's mass and centre of mass, where only their combinations enter)
keep the model's value moved the least that fits the base parameters, and say so.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from codegen.config import Config
from codegen.identification import KNOWN
from runtime.errors import InputError
from runtime.excitation import Log, identification_setup, prior, scale_of

CUTOFF_DEFAULT = 8.0   # Hz: the low-pass filter, about three times the trajectory's top harmonic
SKIP_DEFAULT = 1.0     # s: the start of each log left out (the drive's start and the filter's edge)
HAC_LAGS = 12          # thinned samples over which residuals are taken as correlated
# The box is +- COVERAGE_K standard errors, which held the truth in at least COVERAGE of the
# simulated identifications of every parameter (docs/how-to/identify.md: the standard errors
# come out up to a fifth small, and +- 2 held the truth in 89 % of the runs for one of them).
COVERAGE_K = 2.5
COVERAGE = 0.95
QUANTISATION_DRAWS = 6  # re-quantisations of the filtered angles, for the encoders' bias and spread
QUANTISATION_SEED = 0
IDENTIFIED_REL = 0.05  # a base parameter alone counts as identified below this relative standard error


@dataclass(frozen=True)
class Identification:
    """The estimate: base parameters (their expression in the unknowns, value, standard error),
    the parameter vector written to the model, which of its entries were identified and with
    what standard error, the residual's RMS per equation and the samples used."""

    config: Config
    base_names: tuple[str, ...]
    base: np.ndarray
    base_se: np.ndarray
    P: np.ndarray
    unknowns: tuple[str, ...]
    values: np.ndarray
    identified: dict[str, float]  # parameter -> standard error
    uncertain: tuple[str, ...]    # base parameters alone, but too uncertain: the model's value kept
    residual_rms: np.ndarray      # per equation: (1) of each joint, then (2)
    samples: int

    def box(self, k: float = COVERAGE_K) -> dict[str, tuple[float, float]]:
        """+- k standard errors around each identified parameter; around one too uncertain to
        count, the model's own uncertainty (its mismatch, or its box)."""
        v = dict(zip(self.config.robot.param_names, self.values))
        out = {name: (v[name] - k * se, v[name] + k * se) for name, se in self.identified.items()}
        spread = self.config.uncertainty
        if spread > 0:
            out.update({name: (v[name] * (1 - spread), v[name] * (1 + spread)) for name in self.uncertain})
        return out


def read_log(path: Path, config: Config) -> Log:
    """A log in ``simulate``'s or ``run-excitation``'s CSV columns, or an npz of the same
    names: t, q<i>_meas (or q<i>), theta<i>_meas (or theta<i>), lambda<k>_meas (or lambda<k>),
    tau<i>."""
    path = Path(path)
    n, m = config.robot.n, config.robot.m
    try:
        if path.suffix == ".npz":
            with np.load(path) as z:
                data = {k: z[k] for k in z.files}
        else:
            with open(path) as f:
                header = f.readline().strip().split(",")
            table = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
            data = {name: table[:, i] for i, name in enumerate(header)}
    except (OSError, ValueError) as exc:
        raise InputError(f"{path}: cannot be read as a log ({exc})") from None

    def channel(name: str, count: int) -> np.ndarray:
        cols = []
        for i in range(1, count + 1):
            key = next((k for k in (f"{name}{i}_meas", f"{name}{i}") if k in data), None)
            if key is None:
                raise InputError(f"{path}: has no column {name}{i}_meas or {name}{i} (a log needs t, q, theta, "
                                 f"lambda and tau; this config's robot has {n} joints and {m} constraints)")
            cols.append(np.asarray(data[key], dtype=float))
        return np.column_stack(cols)

    if "t" not in data:
        raise InputError(f"{path}: has no column t")
    log = Log(np.asarray(data["t"], dtype=float), channel("q", n), channel("theta", n), channel("lambda", m),
              channel("tau", n))
    for name, values in (("t", log.t), *zip(("q", "theta", "lambda", "tau"), (log.q, log.theta, log.lam, log.tau))):
        if not np.all(np.isfinite(values)):
            raise InputError(f"{path}: column {name} holds a NaN or an infinity")
    h = np.diff(log.t)
    if len(h) < 2 or np.any(np.abs(h - config.simulation.control_period) > 1e-6 * config.simulation.control_period):
        raise InputError(f"{path}: t must step by the config's control_period ({config.simulation.control_period!r} s)")
    return log


def _undone(values: np.ndarray, sensor) -> np.ndarray:
    """The sensor's known offsets taken out: half a count (floor quantisation) and the bias;
    its delay is taken out by :func:`_aligned`."""
    return values + 0.5 * sensor.quantum - sensor.bias


def _aligned(log: Log, config: Config) -> dict[str, np.ndarray]:
    """Each channel moved back by its sensor's delay, all cut to the samples every one covers."""
    s = config.sensors
    # A commanded torque holds from its sample to the next: at a sample, the drive has applied
    # the mean of the one before and its own (half a sample each side).
    tau = np.vstack([log.tau[:1], 0.5 * (log.tau[1:] + log.tau[:-1])])
    chans = {"q": (_undone(log.q, s.q), s.q.delay), "theta": (_undone(log.theta, s.theta), s.theta.delay),
             "lambda": (_undone(log.lam, s.lam), s.lam.delay), "tau": (tau, 0)}
    end = len(log.t) - max(d for _, d in chans.values())
    return {"t": log.t[:end], **{k: v[d:d + end] for k, (v, d) in chans.items()}}


def filtered(log: Log, config: Config, cutoff: float) -> tuple[np.ndarray, dict[str, np.ndarray], np.ndarray]:
    """One log aligned (:func:`_aligned`) and each channel through the zero-phase low-pass
    filter: the times, the filtered channels, and the filter (second-order sections)."""
    from scipy.signal import butter, sosfiltfilt
    h = config.simulation.control_period
    if not 0 < cutoff < 0.25 / h:
        raise InputError(f"--cutoff must be in (0, {0.25 / h:g}) Hz (a quarter of the sampling rate), got {cutoff!r}")
    a = _aligned(log, config)
    sos = butter(4, cutoff, fs=1.0 / h, output="sos")
    return a["t"], {k: sosfiltfilt(sos, v, axis=0) for k, v in a.items() if k != "t"}, sos


def samples(log: Log, config: Config, cutoff: float, skip: float, requantise: np.random.Generator | None = None,
            once: tuple[np.ndarray, dict[str, np.ndarray], np.ndarray] | None = None) -> dict[str, np.ndarray]:
    """The filtered, differentiated and thinned samples of one log; with ``requantise``, of the
    filtered angles quantised again by their encoders (from a random fraction of a count),
    as a draw of what the quantisers do to a signal like this one. ``once`` is the log's
    :func:`filtered`, when it is at hand (each draw filters only the angles again)."""
    from scipy.signal import sosfiltfilt
    h = config.simulation.control_period
    t, f, sos = filtered(log, config, cutoff) if once is None else once
    f = dict(f)
    for k, sensor in (("q", config.sensors.q), ("theta", config.sensors.theta)):
        if requantise is not None and sensor.quantum > 0:
            Q = sensor.quantum
            offset = requantise.uniform(0.0, Q, size=f[k].shape[1])
            f[k] = sosfiltfilt(sos, np.floor((f[k] + offset) / Q) * Q + 0.5 * Q - offset, axis=0)
    out = {"t": t, "q": f["q"], "theta": f["theta"], "lambda": f["lambda"], "tau": f["tau"]}
    for k in ("q", "theta"):
        out[f"d{k}"] = np.gradient(f[k], h, axis=0)
        out[f"dd{k}"] = np.gradient(out[f"d{k}"], h, axis=0)
    step = max(1, int(1.0 / (4 * cutoff * h)))
    keep = (t >= t[0] + skip) & (t <= t[-1] - 0.5)
    idx = np.flatnonzero(keep)[::step]
    if len(idx) < 10:
        raise InputError(f"log of {t[-1] - t[0]:.3g} s: too short to identify from after skipping "
                         f"{skip} s and thinning to {4 * cutoff:g} samples per second")
    return {k: v[idx] for k, v in out.items()}


def identify(config: Config, logs: list[Log], cutoff: float = CUTOFF_DEFAULT, skip: float = SKIP_DEFAULT
             ) -> Identification:
    """Weighted least squares on the base regressor of every log (see the module's docstring).
    The config's model is the prior (the scale of each unknown, and what is not identified);
    the geometry and g are known, and taken from [plant], the robot as measured."""
    p0 = prior(config)
    reg, independent, P = identification_setup(config, p0)
    pi0, pk = reg.split(p0)
    n = config.robot.n

    once = [filtered(log, config, cutoff) for log in logs]

    def stacked(requantise=None) -> tuple[np.ndarray, np.ndarray]:
        """Y (samples x 2n equations x base parameters) and b (samples x 2n) of every log."""
        Ys, bs = [], []
        for log, f in zip(logs, once):
            s = samples(log, config, cutoff, skip, requantise, f)
            N = len(s["t"])
            Y, b = reg.function.map(N)(*(s[k].T for k in ("q", "dq", "ddq", "theta", "dtheta", "ddtheta",
                                                              "lambda", "tau")), pi0, pk)
            Ys.append(np.array(Y).T.reshape(N, len(reg.names), 2 * n).transpose(0, 2, 1))
            bs.append(np.array(b).T)
        return np.concatenate(Ys)[:, :, independent], np.concatenate(bs)

    Y, b = stacked()
    col = scale_of(P @ pi0)
    X = Y * col
    # First solve unweighted; each equation's residual spread then weighs it.
    coef = np.linalg.lstsq(X.reshape(-1, X.shape[2]), b.ravel(), rcond=None)[0]
    spread = np.sqrt(np.mean((b - X @ coef) ** 2, axis=0))
    w = 1.0 / np.where(spread > 0, spread, 1.0)

    def solve(Y: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        Xw, bw = Y * col * w[None, :, None], b * w[None, :]
        coef = np.linalg.lstsq(Xw.reshape(-1, Xw.shape[2]), bw.ravel(), rcond=None)[0]
        return coef * col, Xw, bw - Xw @ coef

    beta, Xw, e = solve(Y, b)
    cov = _newey_west(Xw, e) * (col[:, None] * col[None, :])
    if config.sensors.q.quantum > 0 or config.sensors.theta.quantum > 0:
        # An encoder's error is the signal's own, not noise: a slow joint's deflection of a few
        # counts reads the same wrong counts for seconds, and least squares shrinks its
        # stiffness. Quantising the filtered angles again shows what that does here: its mean
        # is taken off the estimate, its spread goes into the covariance.
        rng = np.random.default_rng(QUANTISATION_SEED)
        draws = np.array([solve(*stacked(rng))[0] for _ in range(QUANTISATION_DRAWS)])
        beta = beta - (draws.mean(axis=0) - beta)
        cov = cov + np.cov(draws.T) * (1 + 1 / QUANTISATION_DRAWS)
    se = np.sqrt(np.diag(cov))
    values, identified, uncertain = _parameters(reg, P, independent, beta, se, pi0, pk, config)
    names = tuple(_expression(reg.names, row) for row in P)
    return Identification(config, names, beta, se, P, reg.names, values, identified, uncertain,
                          np.sqrt(np.mean((b - Y @ beta) ** 2, axis=0)), len(b))


def _newey_west(Xw: np.ndarray, e: np.ndarray) -> np.ndarray:
    """(A^T A)^-1 S (A^T A)^-1, S from each sample's score over HAC_LAGS lags (Bartlett weights)."""
    A = Xw.reshape(-1, Xw.shape[2])
    bread = np.linalg.inv(A.T @ A)
    score = np.einsum("ser,se->sr", Xw, e)
    S = score.T @ score
    for lag in range(1, HAC_LAGS + 1):
        G = score[lag:].T @ score[:-lag]
        S += (1 - lag / (HAC_LAGS + 1)) * (G + G.T)
    return bread @ S @ bread


def _parameters(reg, P, independent, beta, se, pi0, pk, config):
    """The parameter vector the model file gives, the identified entries' standard errors, and the
    entries too uncertain to count: the unknowns move from the model's the least (relative to
    their size) that fits beta, and a base parameter that is one unknown alone takes beta's value
    where its relative standard error is below IDENTIFIED_REL, or else keeps the model's."""
    pi = _consistent(reg, P, beta, pi0, pk)
    identified, uncertain = {}, []
    for row, j in enumerate(independent):
        name = reg.names[j]
        if np.count_nonzero(np.abs(P[row]) > 1e-12) != 1 or name not in config.robot.param_names:
            continue
        if se[row] < IDENTIFIED_REL * abs(beta[row]):
            identified[name] = float(se[row])
        else:
            pi[j] = pi0[j]
            uncertain.append(name)
    return reg.join(pi, pk), identified, tuple(uncertain)


def _consistent(reg, P, beta, pi0, pk) -> np.ndarray:
    """The unknowns nearest the model's (relative to their size) with P pi = beta that are a
    physical body: each link's mass > 0, its centre of mass on the link (0 <= lc <= l) and its
    inertia about the centre > 0, as the config's reader requires. The least-change solution,
    and where it is no body, that nearest one found by SLSQP."""
    from scipy.optimize import minimize
    s = scale_of(pi0)
    pi = pi0 + s * (np.linalg.pinv(P * s) @ (beta - P @ pi0))
    known = dict(zip(reg.known, pk))
    links = sorted({name[3:] for name in reg.names if name.startswith("mlc")})
    if not links:
        return pi
    at = {name: i for i, name in enumerate(reg.names)}

    def body(x: np.ndarray) -> np.ndarray:
        """Each link's m, (l m - m lc) and (I - (m lc)^2 / m), all to be > 0 (scaled)."""
        out = []
        for j in links:
            m, mlc, inertia = (x[at[f"{k}{j}"]] * s[at[f"{k}{j}"]] for k in ("m", "mlc", "I"))
            length = known.get(f"l{j}", np.inf)
            out += [m / s[at[f"m{j}"]], (length * m - mlc) / s[at[f"mlc{j}"]] if np.isfinite(length) else 1.0,
                    (inertia - mlc**2 / m) / s[at[f"I{j}"]] if m > 0 else -1.0]
        return np.array(out) - 1e-3
    x = pi / s
    if np.all(body(x) > 0):
        return pi
    r = minimize(lambda z: float(np.sum((z - pi0 / s) ** 2)), x, method="SLSQP",
                 constraints=[{"type": "eq", "fun": lambda z: (P @ (z * s) - beta) / scale_of(beta)},
                              {"type": "ineq", "fun": body}], options={"maxiter": 500, "ftol": 1e-14})
    if not r.success or np.any(body(r.x) < -1e-9):
        raise InputError("no physical bodies fit the identified link parameters (a mass, a centre of mass off its "
                         f"link or a negative inertia): {r.message}; the log may not excite the links")
    return r.x * s


def _expression(names, row) -> str:
    """A base parameter as its combination: "I1 + 1 m2" (coefficients to 4 figures)."""
    terms = [(names[j], c) for j, c in enumerate(row) if abs(c) > 1e-12]
    head, *rest = terms
    text = head[0] if head[1] == 1.0 else f"{head[1]:.4g} {head[0]}"
    for name, c in rest:
        text += f" {'+' if c > 0 else '-'} {abs(c):.4g} {name}"
    return text


def report(ident: Identification) -> list[str]:
    """The base parameters with their standard errors, which were identified, and the residuals."""
    lines = [f"{len(ident.base)} base parameters of {len(ident.unknowns)} unknowns, on {ident.samples} samples:"]
    width = max(len(n) for n in ident.base_names)
    for name, v, se in zip(ident.base_names, ident.base, ident.base_se):
        rel = f"{se / abs(v):.2%}" if v != 0 else "-"
        lines.append(f"  {name:<{width}}  {v:12.6g} +- {se:.3g} ({rel})")
    n = ident.config.robot.n
    lines.append("residual RMS: link side (1) " + ", ".join(f"{r:.3g}" for r in ident.residual_rms[:n])
                 + " N m; motor side (2) " + ", ".join(f"{r:.3g}" for r in ident.residual_rms[n:]) + " N m")
    return lines


def model_file(ident: Identification, k: float = COVERAGE_K, source: str = "") -> str:
    """identified.toml: the report as comments, then [model] with the values and a box of +- k
    standard errors on each identified parameter."""
    from runtime.modelfile import model_document
    combined = [name for name in ident.config.robot.param_names if not KNOWN.fullmatch(name)
                and name not in ident.identified and name not in ident.uncertain]
    header = "".join(f"# {line}\n" for line in [
        f"Identified by `fjr identify {ident.config.path.name}{' ' + source if source else ''}`.", *report(ident),
        f"The box is +- {k:g} standard errors of each identified parameter (relative error under "
        f"{IDENTIFIED_REL:.0%}): {', '.join(ident.identified) or 'none'}"
        + (f"; it holds the truth in {COVERAGE:.0%} of identifications." if k == COVERAGE_K else "."),
        *([f"Too uncertain to count, so the model's values with its own {ident.config.uncertainty:.0%} box: "
           f"{', '.join(ident.uncertain)}."] if ident.uncertain else []),
        *([f"Not identifiable on their own (only their combinations above are), so the model's values moved the "
           f"least that fits them, with no box: {', '.join(combined)}."] if combined else [])]) + "\n"
    return model_document(ident.config, ident.values, ident.box(k), header)


def check_cutoff(cutoff: float, skip: float) -> None:
    if not (isinstance(cutoff, (int, float)) and math.isfinite(cutoff) and cutoff > 0):
        raise InputError(f"--cutoff must be a frequency > 0 (Hz), got {cutoff!r}")
    if not (isinstance(skip, (int, float)) and math.isfinite(skip) and skip >= 0):
        raise InputError(f"--skip must be >= 0 (s), got {skip!r}")
