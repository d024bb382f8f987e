"""``tfdaemon calibrate LOG...``: rule thresholds from fault-free logs, written as config.

The logs go through the daemon's replay path; the judged rule-1 residual and the
theta deviation rule 2 judges are fitted by peaks over threshold for a target false-alarm
rate (see :mod:`tfdaemon.calibrate` for the method and how many hours it needs). With
``-o OUT.yaml`` the full configuration (the input's, with the calibrated values and
absolute paths) is written and validated; without it the values are printed.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from tfdaemon.cli._common import default_config_path


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser(
        "calibrate",
        help="derive rule thresholds from fault-free logs for a target false-alarm rate",
        description=(
            "Replay fault-free logs (any format tfdaemon replay reads) through the daemon's "
            "pipeline and derive the rule-1 residual threshold (and, where needed, a wider "
            "theta band) for a target false-alarm rate, by a peaks-over-threshold fit of "
            "per-minute maxima. Writes a full configuration that check-config accepts."
        ),
    )
    p.add_argument("logs", nargs="+", type=Path, metavar="LOG", help="fault-free logs")
    p.add_argument("-c", "--config", type=Path, default=None, help="configuration file")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override a config value (dotted key) before calibrating")
    p.add_argument("--target-far", type=float, default=1.0, metavar="PER_1000H",
                   help="target false alarms per 1000 h (default 1)")
    p.add_argument("--block-s", type=float, default=60.0,
                   help="block length of the maxima [s] (default 60)")
    p.add_argument("--channel", default=None,
                   help="log channel (default: the config's bus.channel; 'all': every one)")
    p.add_argument("-o", "--output", type=Path, default=None, metavar="OUT.yaml",
                   help="write the calibrated configuration here")
    p.add_argument("--json", action="store_true", help="print the calibration as JSON")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from tfdaemon.calibrate import CalibrationError, calibrate_logs, calibrated_config_text
    from tfdaemon.cli.replay import parse_sets
    from tfdaemon.config import load_config, parse_config
    from tfdaemon.errors import ConfigError, TfdError

    cfg_path = args.config or default_config_path()
    sets = parse_sets(args.set)
    cfg = load_config(cfg_path, overrides=sets or None)
    cal = calibrate_logs(cfg, args.logs, target_per_1000h=args.target_far,
                         block_s=args.block_s, channel=args.channel)
    if args.output is not None:
        out: Path = args.output
        cmd = "tfdaemon calibrate " + " ".join(str(p) for p in args.logs)
        text = calibrated_config_text(cfg, cal, command=cmd, overrides=sets)
        try:
            parse_config(text, base_dir=out.resolve().parent, source=out)
        except ConfigError as err:  # a bug here, not the user's: say so plainly
            raise CalibrationError(f"the calibrated config does not validate: {err}") from err
        try:
            out.write_text(text, encoding="utf-8")
        except OSError as err:
            raise TfdError(f"{out}: cannot write: {err.strerror or err}") from err
    if args.json:
        sys.stdout.write(json.dumps(cal.as_dict()) + "\n")
    else:
        f = cal.residual
        print(f"{len(cal.logs)} log(s), {cal.hours:.3f} h, {cal.judged} judged samples in "
              f"{f.blocks} {args.block_s:g}-s wheel-blocks")
        print(f"rule 1: peaks over u = {f.u:.4g} rad/s ({f.exceedances} exceedances): GPD "
              f"sigma {f.sigma:.4g}, xi {f.xi:.3g}; {args.target_far:g} per 1000 h at "
              f"{f.evt_value:.4g} rad/s; largest judged residual {f.largest_seen:.4g}")
        print(f"  residual_threshold_rad_s: {cal.values['rules.residual_threshold_rad_s']} "
              f"(configured {cal.configured['rules.residual_threshold_rad_s']}, theory "
              f"(2/r) dbar {cal.theory_threshold_rad_s:.4g})")
        print(f"rule 2: {cal.theta_note}")
        for w in cal.warnings:
            print(f"warning: {w}", file=sys.stderr)
        if args.output is not None:
            print(f"written to {args.output} (tfdaemon check-config -c {args.output})")
    return 0
