"""``predinav experiment kidnap``: lost and found, measured (explore, then kidnap the agent)."""

from __future__ import annotations

import argparse
import json
import sys
from functools import partial
from pathlib import Path

from predinav.commands import _args


def add_kidnap_experiment(sub: argparse._SubParsersAction, common, params) -> None:
    """Add ``experiment kidnap``: ``common(parser, runs)`` adds the flags every experiment
    shares, ``params(args)`` makes the model's parameters from them."""
    p = sub.add_parser(
        "kidnap",
        help="lost and found: explore the route, then put the agent down at random free poses",
        description="Explore the scenario's route once per run, then kidnap the agent KIDNAPS "
        "times: carried to a random free pose, it drives on along the route from there. Writes "
        "kidnap.json (per kidnap: steps_to_lost, steps_to_relocalised, right_place; a summary) "
        "and kidnap.png. The model's lost-and-found is switched on for it. With --odometry the "
        "model also gets the simulated odometry, which feels nothing of a kidnapping.",
    )
    common(p, runs=5)
    p.add_argument("--kidnaps", type=_args.count, default=10, help="kidnaps per run (default 10)")
    p.add_argument(
        "--steps-after",
        type=_args.count,
        default=300,
        metavar="N",
        help="steps driven after each kidnap (default 300)",
    )
    p.add_argument(
        "--route-distance",
        type=_args.non_negative,
        default=1.0,
        metavar="BU",
        help="kidnap poses within this distance of the route (default 1; 0: anywhere free)",
    )
    p.add_argument(
        "--rejoin",
        choices=("ahead", "nearest"),
        default="ahead",
        help="where a kidnapped agent joins the route: the end of the nearest leg, driving on "
        "the way the route goes (ahead, the default), or the nearest waypoint, even one behind "
        "it (nearest)",
    )
    _args.add_odometry_args(p, blind=False)
    p.set_defaults(func=partial(run_kidnap_command, params=params))


def run_kidnap_command(args: argparse.Namespace, params) -> int:
    from predinav.errors import PredinavError
    from predinav.experiments.common import resolve_scenario
    from predinav.experiments.kidnap import KidnapConfig, run_kidnap

    if getattr(args, "relocalisation", None) == "off":
        raise PredinavError(
            "--relocalisation off: the kidnap experiment measures relocalisation and always "
            "switches it on (--model paper keeps the rest of the paper's model)"
        )
    odometry, _ = _args.odometry_config(args)
    config = KidnapConfig(
        scenario=args.scenario,
        runs=args.runs,
        seed=args.seed,
        angle_noise_deg=args.angle_noise,
        depth_noise=args.depth_noise,
        params=params(args),
        kidnaps=args.kidnaps,
        steps_after=args.steps_after,
        route_distance=args.route_distance if args.route_distance > 0 else None,
        odometry=odometry,
        rejoin=args.rejoin,
    )
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)

    def progress(seed: int, k: int) -> None:
        print(f"kidnap: seed {seed}, kidnap {k + 1}/{config.kidnaps}", file=sys.stderr, flush=True)

    result = run_kidnap(config, progress)
    (out / "kidnap.json").write_text(json.dumps(result.to_dict(), indent=2) + "\n")
    import matplotlib.pyplot as plt

    from predinav.plotting.kidnap import plot_kidnap

    fig = plot_kidnap(result, resolve_scenario(config.scenario).world)
    fig.savefig(out / "kidnap.png", dpi=120)
    plt.close(fig)
    s = result.summary()
    print(
        f"kidnap: {s['kidnaps']} kidnaps, lost {s['lost']}, relocalised {s['relocalised']} "
        f"({s['relocalised_within_200_steps']} within 200 steps), right place "
        f"{s['right_place']}, wrong {s['wrong_relocalisations']}"
    )
    print(f"wrote {out / 'kidnap.json'}, {out / 'kidnap.png'}")
    return 0
