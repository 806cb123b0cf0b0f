"""Same-hour ratios: the like-for-like pairs of bench/README.md's reading run alternately, each
pair three times, nothing stored (the machine's speed drifts by up to 1.5x over hours, so the
stored rows of different days are not a baseline for each other).

    wp_pairs.py afc:rk4:1e-4=casadi-map:rk:1e-4 afc:adaptive:1e-5:scaled=diffsol:tsit45:1e-5:scaled ...

prints per pair the walls and the median ratio; the peers' rhs is checked against afc's first, as
for wp.py run."""
import sys

import numpy as np

import common as C
import wp as W


def main(pairs, repeat=3):
    import jam as J
    jam = J.Jam()
    state = np.load(C.OUT / f"jam_state_{W.T0:g}.npy")
    W.check_peers([c for pair in pairs for c in pair.split("=")])
    wall = lambda config: W.run_one(jam, state, config)["wall"]
    for pair in pairs:
        base, other = pair.split("=")
        walls = [(wall(base), wall(other)) for _ in range(repeat)]
        a, b = np.median([w[0] for w in walls]), np.median([w[1] for w in walls])
        print(f"{base}: {', '.join(f'{w[0]:.2f}' for w in walls)} s; {other}: {', '.join(f'{w[1]:.2f}' for w in walls)} s; "
              f"medians {a:.2f} and {b:.2f} s, ratio {b / a:.2f}", flush=True)


if __name__ == "__main__":
    main(sys.argv[1:])
