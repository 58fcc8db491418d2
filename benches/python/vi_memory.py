"""Peak memory and time of one value-iteration solve on a windy world, per sweep order.

    python benches/python/vi_memory.py 1024 auto      # slippery + wind, the default order
    python benches/python/vi_memory.py 1024 value     # the value order (copies the model's stages)
    python benches/python/vi_memory.py 1024 auto det  # deterministic moves + wind

Run each order in its own process (the peak RSS is the process's). The issue-10 budget: a
1024x1024 slippery + wind world within 1 GiB.
"""

from __future__ import annotations

import resource
import sys
import time

import eirl


def main() -> None:
    n, order = int(sys.argv[1]), sys.argv[2]
    slippery = not (len(sys.argv) > 3 and sys.argv[3] == "det")
    world = eirl.GridWorld(eirl.GridMap.parse(f"random:{n}:0.8:7"), is_slippery=slippery, wind=0.1)
    t = time.perf_counter()
    r = eirl.value_iteration(world, gamma=0.99, tol=1e-6, order=order, full=True)
    wall = time.perf_counter() - t
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    kind = "slippery" if slippery else "deterministic"
    print(f"{n}x{n} {kind} + wind, order {order}: {wall:.1f} s, peak RSS {peak:.0f} MB ({r.iterations} sweeps)")


if __name__ == "__main__":
    main()
