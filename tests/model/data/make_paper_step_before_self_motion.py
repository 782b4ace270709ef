"""How paper_step_before_self_motion.npz was made: run at commit c4309f8 (the code just before
self-motion entered the Navigator) as

    PYTHONPATH=src python tests/model/data/make_paper_step_before_self_motion.py OUT.npz

(the record was cut from a 3000-step rooms run: the same first 2000 steps). The paper's step
on loop (seed 0), and on a generated rooms world with relaxation, relocalisation and all-round
contexts on: per step the local estimate (x, y, heading), the active place cell (-1: none) and
the events."""
import sys
from dataclasses import replace

import numpy as np

from predinav.experiments.common import resolve_scenario, vision_params
from predinav.model.params import NavigatorParams
from predinav.session import RouteDriver, Session
from predinav.sim import Simulation


def run(name, params, steps):
    sc = resolve_scenario(name)
    sim = Simulation(sc, vision_params(0.5, 0.01), 0)
    rows, events = [], []
    def hook(session, e):
        rows.append((e.position[0], e.position[1], e.heading,
                     -1 if e.place_cell is None else e.place_cell))
        events.append(" ".join(ev.name for ev in e.events))
    s = Session(sim, params=params, hooks=[hook])
    s.run(RouteDriver(sim), max_steps=steps)
    return np.array(rows, dtype=float), np.array(events)

def all_on():
    p = NavigatorParams()
    return replace(p, relaxation=replace(p.relaxation, enabled=True),
                   relocalisation=replace(p.relocalisation, enabled=True),
                   place_cell=replace(p.place_cell, all_round=True))

out = {}
for key, name, p, n in (("loop_paper", "loop", NavigatorParams(), 1735),
                        ("rooms_all_on", "generate:rooms:7", all_on(), 2000)):
    out[key], out[key + "_events"] = run(name, p, n)
np.savez_compressed(sys.argv[1], **out)
for k, v in out.items():
    print(k, v.shape, v[-1])
