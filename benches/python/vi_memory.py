"""Peak memory and time of one value-iteration solve on a slippery + wind world, per sweep order.

    python benches/python/vi_memory.py 1024 auto      # the default order
    python benches/python/vi_memory.py 1024 value     # the value order (copies the model's rows)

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
    world = eirl.GridWorld(eirl.GridMap.parse(f"random:{n}:0.8:7"), is_slippery=True, wind=0.1)
    t = time.perf_counter()
    r = eirl.value_iteration(world, gamma=0.99, tol=1e-6, order=order, full=True)
    wall = time.perf_counter() - t
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"{n}x{n} slippery + wind, order {order}: {wall:.1f} s, peak RSS {peak:.0f} MB ({r.iterations} sweeps)")


if __name__ == "__main__":
    main()
