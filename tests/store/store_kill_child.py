"""Child process of the kill -9 test: writes the synthetic stream into a map forever, printing
each place cell id once its transaction is committed."""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))

from store_synth import iterate  # noqa: E402

from predinav.model.graph import NavigationGraph  # noqa: E402
from predinav.store import MapStore  # noqa: E402


def main(path: str) -> None:
    store = MapStore.create(path)
    writer = store.writer()
    graph = NavigationGraph()
    i = 0
    while True:
        iterate(graph, i)
        stats = writer.sync(graph, {"active": i, "position": [0.0, 0.0], "heading": 0.0})
        assert stats.committed and stats.new_cells == (i,)
        print(i, flush=True)
        i += 1


if __name__ == "__main__":
    main(sys.argv[1])
