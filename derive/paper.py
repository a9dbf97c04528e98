"""The typos of Gao Yang (2014) that this toolkit corrects, in one list.

Each entry: (where, as printed, as corrected).  docs/equations.md is
generated from it; tests/test_paper.py proves the corrected ring equations.
"""

TYPOS = (
    ("eq. (4)", r"$(m_1 + J_1/R_1^2)\ddot x_i$ and $(c_n + c_1)\dot x_i$",
     r"$\ddot x_1$ and $\dot x_1$: the drive-node row is written for node 1"),
    ("eq. (5)", r"$(c_{j-1} + c_j)\dot x_i$", r"$(c_{j-1} + c_j)\dot x_j$"),
    ("eq. (9)", r"$S_i + S_{i+1} = G_{ij}[1 + \ddot x_{r2} - \ddot x_{r1}/g]$",
     r"$S_i + S_{i+1} = G_{ij}[1 - \ddot y/g]$ with carriage travel $y$: "
     r"$M_t \ddot y = M_t g - (T_{t-1} + T_t)$"),
    ("eq. (14)", r"$x_t + \theta\Delta t\,\dot x_t + \frac{\theta\Delta t^2}{6}(\ddot x_{t+\theta\Delta t} - 2\ddot x_t)$",
     r"$x_t + \theta\Delta t\,\dot x_t + \frac{\theta^2\Delta t^2}{6}(\ddot x_{t+\theta\Delta t} + 2\ddot x_t)$"),
    ("eq. (17)", r"$[M]\ddot x = [C]\dot x + [K]x = F$", r"$[M]\ddot x + [C]\dot x + [K]x = F$"),
    ("eq. (22)", r"left side $\ddot x_{t+\theta\Delta t}$", r"left side $\ddot x_{t+\Delta t}$"),
    ("eq. (23)", r"$\dot x_{t+\tau} = \dot x_t + \frac{\Delta t}{2}(\ddot x_{t+\theta\Delta t} - \ddot x_t)$",
     r"$\dot x_{t+\Delta t} = \dot x_t + \frac{\Delta t}{2}(\ddot x_{t+\Delta t} + \ddot x_t)$"),
    ("eq. (24)", r"$x_{t+\theta\Delta t} = x_t + \Delta t\,\dot x_t + \frac{\Delta t^2}{6}(\ddot x_{t+\theta\Delta t} - 2\ddot x_t)$",
     r"$x_{t+\Delta t} = x_t + \Delta t\,\dot x_t + \frac{\Delta t^2}{6}(\ddot x_{t+\Delta t} + 2\ddot x_t)$"),
    ("Table 1, step 2.1", r"$\theta(\{F\}_{t+\theta\Delta t} - \{F\}_t)$", r"$\theta(\{F\}_{t+\Delta t} - \{F\}_t)$"),
    ("Table 1, step 2.3", r"results labelled $t+\theta\Delta t$",
     r"$\ddot x$, $\dot x$, $x$ at $t+\Delta t$; with $a_7 = \Delta t/2$, $a_8 = \Delta t^2/6$ as printed"),
)
