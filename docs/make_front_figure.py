"""Draw the README's figure: sphere_keyframe_2d by the skeletal method, the fluid and its skeletal
particles at four times, the target disk in red. Run from the repository root:

    .venv/bin/python docs/make_front_figure.py      # writes docs/img/sphere_keyframe_2d.png
"""

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from skelsph.build import build  # noqa: E402
from skelsph.case import load_case  # noqa: E402

TIMES = (0.0, 0.3, 0.6, 1.0)  # s: the block, in flight, the disk reached, the disk held


def main(out: Path = Path("docs/img/sphere_keyframe_2d.png")) -> Path:
    case = load_case("sphere_keyframe_2d", tier="coarse")
    sim = build(case, "numba", fallback=True)
    control = sim.effect("skeletal_control")
    fig, axes = plt.subplots(1, len(TIMES), figsize=(11, 2.9))
    circle = np.linspace(0, 2 * np.pi, 200)
    for ax, t in zip(axes, TIMES):
        while sim.state.time < t - 1e-12:
            sim.step(t)
        x = sim.state.position[sim.state.fluid]
        xc, _, _ = control.motion.state(sim.state.time)
        ax.plot(0.15 + 0.1 * np.cos(circle), 0.1 * np.sin(circle), "r-", lw=1.2)
        ax.plot(x[:, 0], x[:, 1], ".", ms=2.2, color="tab:blue")
        ax.plot(xc[:, 0], xc[:, 1], "*", ms=5, color="k")
        ax.set_xlim(-0.22, 0.28)
        ax.set_ylim(-0.14, 0.14)
        ax.set_aspect("equal")
        ax.set_xticks([])
        ax.set_yticks([])
        ax.set_title(f"t = {sim.state.time:.1f} s", fontsize=9)
    fig.suptitle("sphere_keyframe_2d, skeletal method: fluid (blue), skeletal particles (black), target (red)",
                 fontsize=9)
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=90)
    return out


if __name__ == "__main__":
    print(main())
