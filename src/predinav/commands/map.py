"""``predinav map info FILE``: what a saved map holds."""

from __future__ import annotations

import argparse
import json
import math


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``map`` command and its ``info`` subcommand."""
    p = subparsers.add_parser(
        "map",
        help="inspect a saved map file",
        description="Saved maps are SQLite files written by --map FILE: the navigation graph "
        "(place cells with their contexts, edges), the grid modules, the parameters and the "
        "predinav version. The file is opened read-only and never changed.",
    )
    sub = p.add_subparsers(dest="map_command", metavar="SUBCOMMAND")
    info = sub.add_parser("info", help="print what a map file holds")
    info.add_argument("file", metavar="FILE", help="the map file")
    info.add_argument("--json", action="store_true", help="print it as JSON")
    info.set_defaults(func=run_info)
    p.set_defaults(func=lambda args: (p.print_help(), 2)[1])


def _measured_noise(sums: list[float], params: dict) -> str:
    """What the self-motion filter measured of its sensors' noise (FusionParams.noise_evidence),
    as variance over the declared one."""
    import numpy as np

    from predinav.model.fusion import noise_scales
    from predinav.model.params import FusionParams
    from predinav.store import params_json

    fp = params_json.from_jsonable(FusionParams, params.get("fusion", {}), "fusion")
    view, motion = noise_scales(np.asarray(sums, float), fp)
    pairs = int(sums[-1])
    if fp.noise_evidence is None:
        return f"{pairs} pairs of views measured, not used (noise_evidence None)"
    return (
        f"over the declared variance: the view x {view[0]:.3g} (position), x {view[2]:.3g} "
        f"(heading); the self-motion x {motion[0]:.3g}, x {motion[2]:.3g} ({pairs} pairs of "
        "views; 1: kept as declared)"
    )


def run_info(args: argparse.Namespace) -> int:
    from predinav.store import MapStore

    with MapStore.open(args.file, readonly=True) as store:
        info = store.info()
    if args.json:
        print(json.dumps(info.to_dict(), indent=2, sort_keys=True))
        return 0
    print(f"map file      {info.path} ({info.file_bytes} bytes)")
    print(f"schema        {info.schema}")
    print(f"predinav      created with {info.created_with}, last written with {info.written_with}")
    print(f"created       {info.created}")
    print(f"updated       {info.updated}")
    mean = info.cues / info.place_cells if info.place_cells else 0.0
    print(f"place cells   {info.place_cells} ({info.cues} cues, {mean:.1f} per place cell)")
    print(f"edges         {info.edges}")
    for m in info.grid_modules:
        print(
            f"grid module   {m['index']}: {m['size']} x {m['size']} cells, spacing "
            f"{m['spacing']:g} BU, orientation {m['orientation_deg']:g} deg"
        )
    if info.state is not None and info.state.get("active") is not None:
        s = info.state
        x, y = s["position"]
        print(
            f"last pose     place cell {s['active']}, ({x:.3f}, {y:.3f}) BU, "
            f"heading {s['heading'] * 57.29577951308232:.1f} deg, step {s['step']}"
        )
        fs = s.get("filter")
        if fs is not None:
            bias, scale = fs["sensor"]
            cov = fs.get("covariance")
            sd = "none kept" if cov is None else (
                f"{math.sqrt(max(cov[0][0], 0.0)):.3f}, {math.sqrt(max(cov[1][1], 0.0)):.3f} BU, "
                f"{math.degrees(math.sqrt(max(cov[2][2], 0.0))):.2f} deg"
            )
            print(
                f"self-motion   odometer scale error {100 * scale:+.2f} %, gyro bias "
                f"{math.degrees(bias):+.4f} deg per step; pose deviation {sd}"
            )
            if fs.get("noise"):
                print(f"sensor noise  {_measured_noise(fs['noise'], info.params)}")
        ls = s.get("lost")
        if ls is not None:
            def cells(n: int) -> str:
                return f"{n} place cell{'' if n == 1 else 's'}"

            where = (
                f"lost for {ls['travel']:.1f} BU, {cells(len(ls['fragment']))} made since"
                if ls["lost"] else "not lost"
            )
            print(
                f"lost & found  {where}; {cells(len(ls['abandoned']))} of fragments left "
                "(never taken for the map's)"
            )
    print("parameters")
    for line in _flatten(info.params):
        print(f"  {line}")
    return 0


def _flatten(d: object, prefix: str = "") -> list[str]:
    if isinstance(d, dict):
        out: list[str] = []
        for k in sorted(d):
            out += _flatten(d[k], f"{prefix}.{k}" if prefix else k)
        return out
    if isinstance(d, list) and d and all(isinstance(v, dict) for v in d):
        out = []
        for i, v in enumerate(d):
            out += _flatten(v, f"{prefix}[{i}]")
        return out
    return [f"{prefix} = {json.dumps(d)}"]
