"""Warm update time of each lesson's slider (run by hand, not a test).

The callback of each ``@interact`` cell is read from the lesson source and
called without widgets, as a slider release would call it: a first call
warms up (compiles the fast engine, fills caches), then five more are
timed, CPU time and wall time.  Report the CPU time on a loaded machine
(wall time then mostly measures the wait for a core).

    python benchmarks/slider_timing.py
"""
import io, os, re, statistics, sys, time
from pathlib import Path
import matplotlib
matplotlib.use("Agg")
import matplotlib.pyplot as plt
import jupytext

ROOT = Path(__file__).resolve().parent.parent


def render_all():
    """What ``plt.show()`` costs under ``%matplotlib inline`` with retina PNGs."""
    for n in plt.get_fignums():
        fig = plt.figure(n)
        fig.savefig(io.BytesIO(), format="png", dpi=2 * fig.dpi, bbox_inches="tight")
    plt.close("all")

def explore_of(path, ns):
    nb = jupytext.read(path)
    src = next(c.source for c in nb.cells if c.cell_type == "code" and "@interact" in c.source)
    src = re.sub(r"@interact\((.|\n)*?\)\)\ndef", "def", src)   # the decorator, no widgets
    src = src.replace("plt.show()", "render_all()")
    ns["render_all"] = render_all
    exec(src, ns)
    return ns[re.findall(r"^def (\w+)\(", src, re.M)[-1]]

SETUP = {
"01-arm-model": ("import numpy as np, matplotlib.pyplot as plt, manipctl as mc\narm = mc.ArmParams()\n"
                 "def draw_arm(q, ax=None, **style):\n    elbow, tip = mc.forward_kinematics(arm, q)\n"
                 "    ax = ax or plt.gca()\n    ax.plot([0, elbow[0], tip[0]], [0, elbow[1], tip[1]], 'o-', lw=3, **style)\n"
                 "    ax.set_aspect('equal'); ax.set_xlabel('x (m)'); ax.set_ylabel('y (m)')\n"
                 "    ax.set_xlim(-1.1, 1.1); ax.set_ylim(-1.1, 1.1); ax.grid(alpha=0.3)\n    return ax\n",
                 [(0.5, -0.5), (0.6, -0.4), (1.0, 0.2), (-1, 1), (2, 0.3), (0.1, 0.1)]),
"03-gain-design": ("import numpy as np, matplotlib.pyplot as plt, manipctl as mc\nfrom manipctl import design\n",
                   [(0.7, 2.0), (0.5, 3.0), (0.9, 1.0), (0.3, 6.0), (0.7, 4.0), (1.0, 8.0)]),
"04-inverse-dynamics": ("import numpy as np, matplotlib.pyplot as plt, manipctl as mc\nd = np.array([2.0, -1.0])\n",
                        [(12, 21, 10), (5, 30, 3), (30, 100, 100), (1, 1, 0.1), (12, 50, 20), (20, 200, 200)]),
"05-lyapunov": ("import numpy as np, matplotlib.pyplot as plt, manipctl as mc\nd = np.array([1.0, 0.5])\n",
                [(2, 1, 2), (5, 3, 1), (0.5, 0.2, 5), (10, 10, 10), (2, 4, 2), (1, 1, 1)]),
"06-discontinuous": ("import warnings, numpy as np, matplotlib.pyplot as plt, manipctl as mc\nkd = 2.0\n",
                     [(0.05, 1.0), (0.01, 1.5), (0.001, -2), (1.0, 3.0), (0.1, 0.0), (0.003, 2.5)]),
}
L7 = '''
import numpy as np, matplotlib.pyplot as plt, control as ct, manipctl as mc
from manipctl import linear
d0 = np.array([1.0, 0.5]); T_FINAL = 30.0
def steady_amplitude(result, window=2 * np.pi):
    w = result.t >= result.t[-1] - window
    return np.abs(result.error[:, w]).max(axis=1)
nominal = mc.ArmParams()
t = np.linspace(0, T_FINAL, 3001)
qd, dqd, ddqd = mc.paper_reference().sample(t)
E6 = linear.error_tf(12, 21, 10)
'''
def main():
    print(f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
    for stem, (setup, args) in SETUP.items():
        ns = {}
        exec(setup, ns)
        run(stem, explore_of(ROOT / "notebooks" / f"{stem}.md", ns), args)
    ns = {}
    exec(L7, ns)
    nb = jupytext.read(ROOT / "notebooks" / "07-capstone.md")
    pre = next(c.source for c in nb.cells if "def quick_prediction" in c.source)
    exec(pre.split("# the superposition is exact")[0], ns)
    run("07-capstone", explore_of(ROOT / "notebooks" / "07-capstone.md", ns),
        [(0.5, 1.0), (1.0, 2.0), (0.0, 5.0), (2.0, 10.0), (0.25, 0.5), (1.5, 1.0)])

def run(stem, explore, args):
    explore(*args[0])                              # warm: compile, caches
    cpu, wall = [], []
    for a in args[1:]:
        c0, w0 = time.process_time(), time.perf_counter()
        explore(*a)
        cpu.append(time.process_time() - c0); wall.append(time.perf_counter() - w0)
    print(f"{stem:22s} cpu median {statistics.median(cpu):.3f} s (max {max(cpu):.3f}), "
          f"wall median {statistics.median(wall):.3f} s (max {max(wall):.3f})")


if __name__ == "__main__":
    from IPython import display as _d
    _d.display = lambda *a, **k: None      # no repr printing outside a notebook
    main()
