"""PASS or FAIL of one run against the config's ``[targets]``, target by target.

Every alpha joint and every constraint is its own check, so one joint or one
constraint off target fails the run however well the others do. A value that
is NaN (a run that stopped before ``metrics_from``) fails its check.
``simulate``, ``sweep`` and ``suggest-bounds`` all decide with :func:`checks`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Mapping

from codegen.config import Config


@dataclass(frozen=True)
class Check:
    """One target: ``value`` must be <= ``limit`` (or > it, where ``above``)."""

    key: str
    label: str
    value: float
    limit: float
    unit: str = ""
    above: bool = False
    detail: str = ""  # the stop check's text

    @property
    def passed(self) -> bool:
        # Written so that NaN fails either way.
        return self.value > self.limit if self.above else self.value <= self.limit

    def line(self) -> str:
        relation = ">" if self.above else "<="

        def show(v: float) -> str:
            return f"{v:.2%}" if self.unit == "%" else f"{v:.3g}{' ' + self.unit if self.unit else ''}"

        if self.key == "stop":
            return f"{'PASS' if self.passed else 'FAIL'}  {self.label:<30} {self.detail}"
        if math.isnan(self.value):
            return f"{'FAIL':<4}  {self.label:<30} {'not measured':>12} (the run stopped before metrics_from)"
        return f"{'PASS' if self.passed else 'FAIL'}  {self.label:<30} {show(self.value):>12} {relation} {show(self.limit)}"


def checks(metrics: Mapping[str, float], config: Config, stopped: str | None = None,
           springs: bool = False) -> list[Check]:
    """The config's targets checked on a run's ``metrics``; ``stopped`` is why it stopped early, if it did.

    ``springs``: the plant's every contact is a spring (MuJoCo's), so phi is a penetration, and
    no constraint residual is held.
    """
    tg = config.targets
    out = [Check(f"position_error_max_q{j + 1}", f"position error q{j + 1} max", metrics[f"position_error_max_q{j + 1}"],
                 tg.position_error_max, "rad") for j in config.alpha]
    out += [Check(f"force_error_rms_relative_{i + 1}", f"force error lambda{i + 1} rms / peak",
                  metrics[f"force_error_rms_relative_{i + 1}"], tg.force_error_rms_relative, "%")
            for i in range(config.robot.m)]
    if not springs and (not config.contact or not all(c.compliant for c in config.contact)):  # nothing to hold
        out.append(Check("constraint_residual_max", "constraint residual |phi| max",
                         metrics["constraint_residual_max"], tg.constraint_residual_max))
    if math.isfinite(tg.tau_max):
        out.append(Check("tau_max_whole_run", "|tau| applied max, from t = 0", metrics["tau_max_whole_run"],
                         tg.tau_max, "N m"))
    if math.isfinite(tg.lambda_min):
        since = "from contact" if config.approach is not None else "from t = 0"
        out += [Check(f"lambda_min_{i + 1}", f"lambda{i + 1} min, {since}", metrics[f"lambda_min_{i + 1}"],
                      tg.lambda_min, "N", above=True) for i in range(config.robot.m)]
    if math.isfinite(tg.impact_force_max):
        out.append(Check("impact_force_max", "impact force max, 2 s after contact", metrics["impact_force_max"],
                         tg.impact_force_max, "N"))
    out.append(Check("stop", "no fatal stop", 0.0 if stopped else 1.0, 0.5, above=True,
                     detail=f"stopped: {stopped}" if stopped else "ran to t_end"))
    return out


def passed(results: list[Check]) -> bool:
    return all(c.passed for c in results)


def summary_line(results: list[Check]) -> str:
    missed = [c for c in results if not c.passed]
    if not missed:
        return f"verdict: PASS, all {len(results)} targets met"
    return (f"verdict: FAIL, {len(missed)} of {len(results)} targets missed: "
            + ", ".join(c.label for c in missed))


def record(results: list[Check]) -> dict:
    """The verdict as ``metrics.json`` stores it."""
    return {"pass": passed(results),
            "targets": [{"key": c.key, "value": c.value, "limit": c.limit,
                         "relation": ">" if c.above else "<=", "pass": c.passed}
                        for c in results if c.key != "stop"]
            + [{"key": "stop", "pass": c.passed, "detail": c.detail} for c in results if c.key == "stop"]}
