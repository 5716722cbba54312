"""``pwb design evaluate | compare | sweep``: the light-layout designer.

``evaluate`` scores one rig over an object set (floor, coverage, blind spot, pointing,
cost; ``--render`` the pipeline on the twin too) into a report folder; ``compare`` does the
same for several rigs on the same objects and poses and says where they differ beyond the
spread of the poses; ``sweep`` searches the rig fields a spec names (grid, random, TPE),
on a local process pool or on Ray (``--engine ray [--address ...]``), resumably. The work
is in :mod:`pwb.design`.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from pwb.cli.console import Command, say

DEFAULT_OUT = Path("out/design")


def _engine_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--engine", choices=("local", "ray"), default="local",
                   help="local process pool (default) or Ray")
    p.add_argument("--address", default=None,
                   help="Ray cluster address (default: a local Ray instance for the run)")
    p.add_argument("--workers", type=int, default=None,
                   help="worker processes / local Ray CPUs (default: all cores)")
    p.add_argument("--no-progress", dest="progress", action="store_false",
                   help="no progress bar")


def _eval_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--objects", default=None, metavar="NAMES",
                   help="comma-separated library objects (default: cone, pyramid, cylinder, "
                        "mug, box, l_block, watering_can, doll)")
    p.add_argument("--poses", type=int, default=3, help="poses per object (default 3)")
    p.add_argument("--seed", type=int, default=0, help="pose seed (default 0)")
    p.add_argument("--samples", type=int, default=10_000,
                   help="Metro samples per direction (default 10000)")
    p.add_argument("--render", action="store_true",
                   help="also the rendered pipeline on the twin (slow: minutes per rig)")
    p.add_argument("--coverage-height", type=float, default=0.30, metavar="M",
                   help="height of the coverage map's model object (default 0.30 m)")
    p.add_argument("--calibration-cache", type=Path, default=Path("out/design/calibration"),
                   metavar="DIR", help="where the rendered stage keeps each rig's "
                                       "calibration (default: %(default)s)")
    _engine_args(p)


def args_design(p: argparse.ArgumentParser) -> None:
    sub = p.add_subparsers(dest="design_command", metavar="SUBCOMMAND", required=True)
    e = sub.add_parser("evaluate", help="score one rig: floor, coverage, blind spot, "
                                        "pointing, cost (--render: the pipeline too)")
    e.add_argument("rig", type=Path)
    e.add_argument("--out", type=Path, default=DEFAULT_OUT / "evaluate", metavar="DIR")
    _eval_args(e)
    e.set_defaults(design_func=cmd_evaluate)
    c = sub.add_parser("compare", help="several rigs side by side on the same objects "
                                       "and poses")
    c.add_argument("rigs", type=Path, nargs="+")
    c.add_argument("--out", type=Path, default=DEFAULT_OUT / "compare", metavar="DIR")
    _eval_args(c)
    c.set_defaults(design_func=cmd_compare)
    s = sub.add_parser("sweep", help="search the rig fields a spec names (grid, random, "
                                     "TPE); resumable")
    s.add_argument("spec", type=Path)
    s.add_argument("--out", type=Path, default=DEFAULT_OUT / "sweep", metavar="DIR")
    s.add_argument("--no-confirm", dest="confirm", action="store_false",
                   help="skip the rendered confirmation of the best layouts")
    s.add_argument("--max-trials", type=int, default=None,
                   help="stop after this many trials (resume later with the same --out)")
    s.add_argument("--calibration-cache", type=Path, default=Path("out/design/calibration"),
                   metavar="DIR")
    _engine_args(s)
    s.set_defaults(design_func=cmd_sweep)


def _engine(args):
    from pwb.design.engines import make_engine

    return make_engine(args.engine, workers=args.workers, address=args.address,
                       progress=args.progress)


def _objects(args):
    from pwb.design.objects import DEFAULT_OBJECTS, check_names

    if args.objects is None:
        return DEFAULT_OBJECTS
    return check_names(o.strip() for o in args.objects.split(",") if o.strip())


def _check_rig(path: Path) -> None:
    from pwb.rig import load_rig

    load_rig(path)  # a ConfigError names the field


def _report(args: argparse.Namespace, rigs: list) -> int:
    """Evaluate ``rigs`` on the same objects and poses and write the report (one rig:
    ``evaluate``; several: ``compare``)."""
    from pwb.design.report import write_compare

    objects = _objects(args)
    for r in rigs:
        _check_rig(r)
    with _engine(args) as engine:
        res = write_compare(rigs, args.out, objects=objects, poses=args.poses,
                            seed=args.seed, samples=args.samples, render=args.render,
                            engine=engine, coverage_height=args.coverage_height,
                            calibration_root=args.calibration_cache)
    for line in res["summary_lines"]:
        say(line)
    say(f"wrote {args.out / 'report.html'}")
    return 0


def cmd_evaluate(args: argparse.Namespace) -> int:
    return _report(args, [args.rig])


def cmd_compare(args: argparse.Namespace) -> int:
    return _report(args, list(args.rigs))


def cmd_sweep(args: argparse.Namespace) -> int:
    from pwb.design.spec import load_spec
    from pwb.design.sweep import run_sweep, write_outputs

    spec = load_spec(args.spec)
    with _engine(args) as engine:
        state = run_sweep(spec, args.out, engine, report=say, max_trials=args.max_trials)
        summary = write_outputs(spec, args.out, state)
        say(f"{len(state['trials'])} trials ({len(state['ran'])} run now); best:")
        for r in summary["best"][:5]:
            say(f"  #{r['rank']} trial {r['trial']}: {spec.objective} {r['value']:.3f}, "
                f"{r['lights']} lights, coverage {r['coverage_pct']:.1f} % -> {r['rig']}")
        if args.confirm and spec.confirm.get("render") and summary["best"]:
            from pwb.design.report import confirm_best

            conf = confirm_best(spec, args.out, summary, engine,
                                calibration_root=args.calibration_cache)
            for line in conf["summary_lines"]:
                say(line)
    say(f"wrote {args.out / 'best.md'} and {args.out / 'pareto.png'}")
    return 0


def cmd_design(args: argparse.Namespace) -> int:
    return args.design_func(args)


COMMANDS = [
    Command("design", "the light-layout designer: evaluate, compare and sweep rigs",
            cmd_design, args_design),
]
