"""The commands ``tendon-gym-fit`` (fit a plant to logs) and ``tendon-gym-excite`` (write
an excitation experiment and the log it should give)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

FIT_DEFAULT = ["tendon.stiffness", "link.inertia", "motor.coulomb", "motor.damping",
               "motor.amp_gain"]


def _config(items: list[str], parser: argparse.ArgumentParser) -> Any:
    """The starting plant from KEY=VALUE overrides (as ``train.py --env-kwargs``)."""
    import yaml

    from tendon_gym.core.config import EnvConfig

    kw: dict[str, Any] = {}
    for item in items:
        if "=" not in item:
            parser.error(f"--set expects section=VALUE, got {item!r}")
        k, v = item.split("=", 1)
        kw[k.strip()] = yaml.safe_load(v)
    try:
        return EnvConfig.from_overrides(**kw)
    except (TypeError, ValueError) as e:
        parser.error(f"--set: {e}")


def fit_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="tendon-gym-fit",
        description="Fit the simulator's constants to logs of the rig (tendon_gym.sysid): "
                    "replays the logged commands on segments, each from the state "
                    "estimated from the log, and adjusts the chosen constants until the "
                    "simulated sensors match the measured ones. Writes report.md (values, "
                    "uncertainties, identifiability, validation, plots), fit.json, "
                    "overrides.json and randomize.json to --out.",
        epilog="example: tendon-gym-fit rig.csv --fit tendon.stiffness link.inertia "
               "--set motor='{current_lag: 5e-4}' --out runs/fit")
    p.add_argument("logs", nargs="+", type=Path, help="log files (CSV or Parquet)")
    p.add_argument("--fit", nargs="+", default=FIT_DEFAULT, metavar="SECTION.FIELD",
                   help=f"parameters to fit (default: {' '.join(FIT_DEFAULT)})")
    p.add_argument("--bounds", nargs="*", default=[], metavar="SECTION.FIELD=LOW:HIGH",
                   help="bounds (default start/3 … start×3; needed for one that starts at 0)")
    p.add_argument("--set", nargs="*", default=[], metavar="SECTION=VALUE",
                   help="the starting plant's known constants, e.g. tendon='{path_friction: "
                        "2}' (as train.py --env-kwargs)")
    p.add_argument("--segment", type=float, default=0.5, help="segment length, s (0.5)")
    p.add_argument("--validation", type=float, default=0.2,
                   help="share of each log's segments held out (0.2)")
    p.add_argument("--iterations", type=int, default=30, help="at most (30)")
    p.add_argument("--out", type=Path, required=True,
                   help="output folder: new or empty (--overwrite replaces a fit there)")
    p.add_argument("--overwrite", action="store_true",
                   help="replace a fit written there before (only the files it wrote)")
    return p


def fit_main(argv: list[str] | None = None) -> int:
    p = fit_parser()
    args = p.parse_args(argv)
    from tendon_gym.agents.common.outdir import OutputError, check, writing

    try:
        check(args.out, "tendon-gym-fit", overwrite=args.overwrite)
    except OutputError as e:
        p.error(f"--out: {e}")
    from tendon_gym.sysid import FitSettings, fit, read_log
    from tendon_gym.sysid.problem import check_names
    from tendon_gym.sysid.report import write_report

    cfg = _config(args.set, p)
    bounds = {}
    for item in args.bounds:
        try:
            name, rng = item.split("=", 1)
            lo, hi = (float(x) for x in rng.split(":"))
        except ValueError:
            p.error(f"--bounds expects section.field=low:high, got {item!r}")
        bounds[name] = (lo, hi)
    try:
        check_names(args.fit, cfg)
        settings = FitSettings(segment=args.segment, validation=args.validation,
                               max_iterations=args.iterations)
        logs = [read_log(f, dt=cfg.sim.dt, voltage_max=cfg.motor.voltage_max, cfg=cfg)
                for f in args.logs]
    except (ValueError, FileNotFoundError) as e:
        p.error(str(e))
    command = " ".join(["tendon-gym-fit", *(argv if argv is not None else sys.argv[1:])])
    try:
        result = fit(logs, args.fit, cfg, bounds, settings, progress=print)
        refit = refit_commands(result, args)
        failed = failure(result)
        with writing(args.out, "tendon-gym-fit", overwrite=args.overwrite):
            write_report(result, logs, args.out, command, refit, failed)
    except KeyboardInterrupt:
        print("\ninterrupted: nothing was written", file=sys.stderr)
        return 130
    except ValueError as e:
        p.error(str(e))
    for line in refit:
        print(f"  refit: {line}")
    for n in result.names:
        sd = result.std.get(n)
        print(f"{n}: {result.start[n]:.5g} -> {result.values[n]:.5g}"
              + (" (held: not identifiable)" if n in result.held else
                 f" ± {sd:.2g}" if sd is not None else ""))
    if result.validation:
        b, a = result.validation["before"], result.validation["after"]
        print(f"held-out RMS joint error: {b['rms_joint_error_deg']:.3f}° before, "
              f"{a['rms_joint_error_deg']:.3f}° after")
    if failed:
        print(f"error: the fit failed: {failed} No overrides were written; see "
              f"{args.out / 'report.md'}", file=sys.stderr)
        return 1
    print(f"wrote {args.out / 'report.md'}")
    return 0


def failure(result: Any) -> str:
    """Why a fit is not to be used, or "": it did not lower the held-out error, or it
    stopped where it started while the model does not explain the logs."""
    v = result.validation
    if not result.improved:
        return (f"it did not lower the held-out error ({v['before']['rms_joint_error_deg']:.3f}° "
                f"before, {v['after']['rms_joint_error_deg']:.3f}° after).")
    if not result.moved and not result.adequacy.get("explained", True):
        return ("it stopped where it started, and the model does not explain the logs "
                f"({result.adequacy['ratio']:.1f}x the noise). A parameter on a bound "
                "cannot move: give it bounds around its start.")
    return ""


def refit_commands(result: Any, args: argparse.Namespace) -> list[str]:
    """The commands that refit with each candidate the score test names (the fit's own
    arguments, the candidate added; bounds from 0 for one that is 0 now)."""
    out = []
    for c in result.adequacy.get("candidates", [])[:3]:
        parts = ["tendon-gym-fit", *map(str, args.logs), "--fit", *args.fit, c["name"]]
        bounds = list(args.bounds)
        if c["start"] == 0:
            bounds.append(f"{c['name']}=0:{max(20 * abs(c['estimate']), 1e-3):.3g}")
        if bounds:
            parts += ["--bounds", *bounds]
        if args.set:
            parts += ["--set", *(f"'{s}'" if " " in s else s for s in args.set)]
        parts += ["--out", f"{args.out}_{c['name'].split('.')[-1]}"]
        out.append(" ".join(parts))
    return out


def excite_main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(
        prog="tendon-gym-excite",
        description="Write an excitation experiment for the rig (tendon_gym.sysid.excite): "
                    "the paper's controller in tracking form follows smooth moves to "
                    "random targets within the plant's limits, with the tension bias "
                    "stepped; plan.csv is the schedule (t, reference, reference_rate, "
                    "bias_tension), expected_log.csv the log the simulator expects, "
                    "identifiability.md what that log tells of each parameter.")
    p.add_argument("--seconds", type=float, default=60.0, help="length (60 s)")
    p.add_argument("--seed", type=int, default=0, help="seed of the random targets")
    p.add_argument("--set", nargs="*", default=[], metavar="SECTION=VALUE",
                   help="the plant to simulate it on (default nominal)")
    p.add_argument("--fit", nargs="+", default=FIT_DEFAULT, metavar="SECTION.FIELD",
                   help="the parameters to check the excitation on")
    p.add_argument("--out", type=Path, required=True, help="output folder: new or empty")
    p.add_argument("--overwrite", action="store_true",
                   help="replace an excitation written there before")
    args = p.parse_args(argv)
    if args.seconds <= 2:
        p.error("--seconds must be above 2")
    from tendon_gym.agents.common.outdir import OutputError, check, writing

    try:
        check(args.out, "tendon-gym-excite", overwrite=args.overwrite)
    except OutputError as e:
        p.error(f"--out: {e}")
    from tendon_gym.agents.common.io import atomic_write_text
    from tendon_gym.sysid import read_log
    from tendon_gym.sysid.excite import plan
    from tendon_gym.sysid.fit import sensitivities
    from tendon_gym.sysid.log import write_log
    from tendon_gym.sysid.problem import check_names

    cfg = _config(args.set, p)
    try:
        check_names(args.fit, cfg)
    except ValueError as e:
        p.error(str(e))
    schedule, log = plan(args.seconds, args.seed, cfg)
    ident = sensitivities([read_log(log, dt=cfg.sim.dt)], args.fit, cfg)
    with writing(args.out, "tendon-gym-excite", overwrite=args.overwrite):
        write_log(schedule, args.out / "plan.csv")
        write_log(log, args.out / "expected_log.csv")
        rows = ["# What the excitation tells of each parameter", "",
                f"{args.seconds:g} s, seed {args.seed}: the relative sensitivity of the "
                "replay residual to each parameter (1 = the most), and the parameters the "
                "fit would hold for being flat or collinear.", "",
                "| parameter | sensitivity | |", "|---|---|---|"]
        for n in args.fit:
            note = ("flat" if n in ident["flat"] else "collinear" if any(
                b == n for _, b, _ in ident["collinear"]) else "identifiable")
            rows.append(f"| `{n}` | {ident['sensitivity'][n]:.2e} | {note} |")
        atomic_write_text(args.out / "identifiability.md", "\n".join(rows) + "\n")
    print(f"wrote {args.out}: plan.csv, expected_log.csv, identifiability.md")
    for n in args.fit:
        print(f"  {n}: sensitivity {ident['sensitivity'][n]:.2e}"
              + (" (not identifiable)" if n not in ident["identifiable"] else ""))
    return 0
