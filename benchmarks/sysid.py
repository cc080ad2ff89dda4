#!/usr/bin/env python
"""System identification on synthetic logs: are the constants recovered, how fast, and is
a parameter the log cannot tell reported as such?

A 60 s log of the excitation experiment (``tendon_gym.sysid.excite``) is recorded on a
plant whose five fitted constants differ from nominal by 20-40 %, with the default
sensor noise and quantisation; the fit starts from nominal. Printed per case: each
constant's true and fitted value and error, the fit's time, and the held-out RMS joint
error after the fit against that of the true constants (the floor the sensors and the
state estimates leave). Cases: the default plant; the same with a 0.5 ms amplifier lag
and 2 N of path friction (in the truth and in the fitted model); the disturbance's
magnitude added to the fit of a log without disturbances. ``--check`` exits 1 unless
every constant is within 3 %, the fit takes at most 60 s, the validation error is within
1.2x the true constants', and the disturbance is reported as not identifiable.

    python benchmarks/sysid.py [--seconds 60] [--check]
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time

import numpy as np

from tendon_gym.core.config import EnvConfig
from tendon_gym.sysid import FitSettings, fit, read_log
from tendon_gym.sysid.excite import plan
from tendon_gym.sysid.problem import get_field, joint_rms, with_values

NAMES = ["tendon.stiffness", "link.inertia", "motor.coulomb", "motor.damping",
         "motor.amp_gain"]
#: true / nominal of each constant
FACTORS = [1.3, 0.7, 1.4, 0.75, 1.25]


def true_rms(result, logs, truth: EnvConfig) -> float:
    """The held-out RMS joint error (°) of the true constants (a fit's floor)."""
    from tendon_gym.sysid.fit import _bounds
    from tendon_gym.sysid.problem import _Problem, channel_scales
    from tendon_gym.sysid.replay import cut

    s = FitSettings()
    seg = cut(logs, s.segment, s.burn_in, truth.sim.dt)
    own = np.arange(len(seg))
    val = seg.take(own[len(own) - int(round(s.validation * len(own))):])
    start = np.array([get_field(truth, n) for n in NAMES])
    log_scale, span, _, _ = _bounds(NAMES, start, {}, 3.0)
    prob = _Problem(logs, val, truth, NAMES, start, log_scale, span,
                    channel_scales(logs, s.weights))
    r = prob.residuals(np.zeros((1, len(NAMES))))[0]
    return joint_rms(r, prob.scale, val)


def case(title: str, base: EnvConfig, seconds: float, extra: list[str] | None = None
         ) -> dict:
    truth = with_values(base, NAMES, np.array([get_field(base, n) * f
                                               for n, f in zip(NAMES, FACTORS, strict=True)]))
    _, log = plan(seconds, seed=11, config=truth)
    logs = [read_log(log)]
    names = NAMES + (extra or [])
    t0 = time.perf_counter()
    res = fit(logs, names, base)
    seconds_fit = time.perf_counter() - t0
    floor = true_rms(res, logs, truth)
    after = res.validation["after"]["rms_joint_error_deg"]
    print(f"\n### {title}\n")
    print("| parameter | nominal | true | fitted | error | ± 1 std |")
    print("|---|---|---|---|---|---|")
    errors = {}
    for n in names:
        if n in NAMES:
            tv = get_field(truth, n)
            errors[n] = res.values[n] / tv - 1
            err = f"{100 * errors[n]:+.2f} %"
        else:
            tv, err = get_field(truth, n), "held" if n in res.held else "fitted"
        sd = res.std.get(n)
        print(f"| `{n}` | {get_field(base, n):.5g} | {tv:.5g} | {res.values[n]:.5g} | {err} "
              f"| {f'{sd:.2g}' if sd is not None else 'not identifiable'} |")
    before = res.validation["before"]["rms_joint_error_deg"]
    print(f"\nfit: {seconds_fit:.1f} s, {res.iterations} iterations, {res.segments['train']} "
          f"training segments; held-out RMS joint error {before:.3f}° before, "
          f"{after:.3f}° after, {floor:.3f}° with the true constants ({after / floor:.2f}x)")
    return {"errors": errors, "seconds": seconds_fit, "ratio": after / floor,
            "held": res.held}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--seconds", type=float, default=60.0, help="log length (60 s)")
    p.add_argument("--check", action="store_true", help="exit 1 if a target is missed")
    args = p.parse_args(argv)
    nom = EnvConfig()
    lagged = dataclasses.replace(
        nom, motor=dataclasses.replace(nom.motor, current_lag=5e-4),
        tendon=dataclasses.replace(nom.tendon, path_friction=2.0))
    results = [case("the default plant", nom, args.seconds),
               case("0.5 ms amplifier lag and 2 N path friction", lagged, args.seconds),
               case("the disturbance's magnitude added (no disturbance in the log)", nom,
                    args.seconds, ["disturbance.magnitude"])]
    ok = all(abs(e) <= 0.03 for r in results for e in r["errors"].values())
    ok &= all(r["seconds"] <= 60.0 and r["ratio"] <= 1.2 for r in results)
    ok &= "disturbance.magnitude" in results[2]["held"]
    print(f"\ntargets (every constant within 3 %, ≤ 60 s, ≤ 1.2x the true constants' "
          f"validation error, the disturbance not identifiable): "
          f"{'met' if ok else 'MISSED'}")
    return 0 if ok or not args.check else 1


if __name__ == "__main__":
    sys.exit(main())
