"""Child process of the kill -9 test with the real model: explores the arena's route with a map
(``open_or_create_map``), printing each place cell id once the step that created it committed."""

import sys

from predinav.model.navigator import Event
from predinav.sim import Simulation, load_scenario
from predinav.store import open_or_create_map


def main(path: str) -> None:
    sim = Simulation(load_scenario("arena"), seed=4)
    follower = sim.route_follower()
    nav, writer = open_or_create_map(path)
    while True:
        est = nav.step(sim.observe().context)
        writer.after_step(nav, est)  # committed when this returns
        if Event.CREATED in est.events:
            print(est.place_cell, est.step, flush=True)
        command = follower.next_command(sim.true_pose)
        if command is None:
            return
        sim.apply(command)


if __name__ == "__main__":
    main(sys.argv[1])
