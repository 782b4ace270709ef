"""Child process of the two-writers test: opens (or creates) a map through ``open_or_create_map``,
prints "ready" once it holds it, then writes ``n`` place cells of the synthetic stream, one
transaction each, and prints "done". An error is printed as "error: MESSAGE" (exit code 1)."""

import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))

from store_synth import iterate  # noqa: E402

from predinav.errors import PredinavError  # noqa: E402
from predinav.store import open_or_create_map  # noqa: E402


def main(path: str, n: int, pause: float) -> int:
    t0 = time.perf_counter()
    try:
        nav, writer = open_or_create_map(path)
    except PredinavError as exc:
        print(f"error after {time.perf_counter() - t0:.3f} s: {exc}", flush=True)
        return 1
    print("ready", flush=True)
    try:
        for i in range(n):
            iterate(nav.graph, i)
            writer.sync(nav.graph)
            time.sleep(pause)
    finally:
        writer.close()
    print("done", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1], int(sys.argv[2]), float(sys.argv[3])))
