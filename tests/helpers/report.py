"""Synthetic results for the report tests and benchmark, following the schemas of
``stlagc check --json``, ``verdict.json`` and ``trajectory.npz`` exactly, and a headless
Chromium driver (selenium) started with the project's flags.

Not a conftest: imported by ``tests/test_report.py`` and ``benchmarks/bench_report.py``.
"""

from __future__ import annotations

import math
import os
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
ARTIFACTS = ROOT / "tests" / "artifacts"  # screenshots: CI test artefacts

CONDITIONS = [
    ("task-acyclic", "assmp:task", "Task dependency graph G^t is acyclic"),
    ("communication-covers-task", "assump:communication", "G^t is covered by the communication graph G^c"),
    ("no-coupling-in-cluster", "subsec:task", "No dynamical coupling inside a cluster"),
    ("cluster-graph-acyclic", "thm:main_dag", "Cluster interconnection graph is acyclic"),
    ("g-full-rank", "assmp:lipschitz", "f, g, h locally Lipschitz and g g^T positive definite"),
    ("rho-concave-well-posed", "assmprho1", "Predicates concave and well-posed"),
    ("rho-opt-positive", "assmprho2", "rho_opt > 0 and a non-zero gradient"),
    ("funnel-intervals", "para:rhomax", "Every funnel parameter inside its interval"),
]


def _conditions(statuses: dict[str, tuple[str, str]]) -> list[dict]:
    out = []
    for code, label, title in CONDITIONS:
        st, det = statuses.get(code, ("ok", "holds"))
        out.append({"code": code, "label": label, "title": title, "status": st, "details": det})
    return out


def _gamma(g0, gi, l, t):
    return (g0 - gi) * np.exp(-l * t) + gi


def _funnel(aid, *, t_star, t_iv, rho0, rho_opt, rho_max, r, g0, ginf, relaxed=False):
    l = -math.log((r + ginf - rho_max) / (-g0 + ginf)) / t_star if rho_max - g0 < r else 0.1
    return {
        "id": aid, "t_star": t_star, "rho_max": rho_max, "r": r, "gamma_0": g0, "gamma_inf": ginf,
        "l": l, "rho0": rho0, "rho_opt": rho_opt, "relaxed": relaxed,
        "intervals": {
            "t_star": list(t_iv),
            "rho_max": [max(0.0, rho0), rho_opt, False, False],
            "r": [0.0, rho_max, False, False],
            "gamma_0": [rho_max - rho0, math.inf, False, False],
            "gamma_inf": [0.0, min(g0, rho_max - r), False, True],
            "l": [0.0 if rho_max - g0 >= r else l, math.inf, True, False],
        },
    }


def _solver(rhs=1800, wall=2.1):
    return {"method": "BDF", "rhs_evaluations": rhs, "jacobian_evaluations": 14, "steps": 412,
            "wall_time_s": wall, "status": "success",
            "message": "The solver successfully reached the end of the integration interval."}


# --------------------------------------------------------------------------- rooms
def rooms_result(n: int = 1000, k: int = 400, *, fail: tuple[int, ...] = (), diag_per_agent: bool = True):
    """Sec. V-A: N rooms on a ring, clusters odd/even, cyclic cluster graph, 996 relaxed funnels."""
    ids = np.arange(1, n + 1)
    odd = ids % 2 == 1

    def nxt(i, s):  # ring index i + s in 1..n
        return (i - 1 + s) % n + 1

    task_txt, deps = [], []
    for i in ids.tolist():
        if i == 1:
            d = [n - 1, 3]
            task_txt.append(f"F[0,5] G[10,20] (abs(T[1] - T[{n - 1}]) <= 2 and abs(T[1] - T[3]) <= 2 "
                            "and abs(T[1] - 23) <= 0.5)")
        elif i == 2:
            d = [n, 4]
            task_txt.append(f"F[0,5] G[10,20] (abs(T[2] - T[{n}]) <= 2 and abs(T[2] - T[4]) <= 2 "
                            "and abs(T[2] - 29) <= 0.5)")
        elif i <= n - 2:
            d = [i + 2]
            task_txt.append(f"F[0,5] G[10,20] (abs(T[{i}] - T[{i + 2}]) <= 2)")
        else:
            d = []
            task_txt.append(f"F[0,25] (abs(T[{i}] - {23 if i % 2 else 29}) <= 0.5)")
        deps.append(d)
    task = [[i, j] for i, d in zip(ids.tolist(), deps) for j in d]
    ring = [[i, nxt(i, 1)] for i in ids.tolist()]
    comm = sorted({(min(a, b), max(a, b)) for a, b in task + ring})
    coupling = [[nxt(i, -1), i] for i in ids.tolist()] + [[nxt(i, 1), i] for i in ids.tolist()]
    clusters = [ids[odd].tolist(), ids[~odd].tolist()]
    agents = [{"id": int(i), "family": "room", "state": ["T"], "slice": [int(i - 1), int(i)],
               "task": task_txt[i - 1], "cluster": 0 if i % 2 else 1, "planar": False}
              for i in ids.tolist()]
    funnels, diags = [], []
    for i in ids.tolist():
        if i in (1, 2):
            f = _funnel(i, t_star=12.0, t_iv=[10.0, 15.0, True, True], rho0=-2.5, rho_opt=0.5,
                        rho_max=0.45, r=0.1, g0=3.5, ginf=0.3)
        elif i <= n - 2:
            f = _funnel(i, t_star=12.0, t_iv=[10.0, 15.0, True, True], rho0=2.0, rho_opt=2.0,
                        rho_max=2.05, r=0.1, g0=2.5, ginf=1.9, relaxed=True)
            if diag_per_agent or i == 3:
                diags.append({"code": "rho-max-relaxed", "severity": "warning",
                              "message": f"agent {i}: rho(x0) = rho_opt = 2, the interval for rho_max is empty; "
                                         "using the documented relaxation rho_max = rho_opt + 0.05",
                              "file": "specs/rooms.yaml", "line": 41, "column": 9,
                              "hint": "funnel.relax: rho_max-above-opt"})
        else:
            f = _funnel(i, t_star=20.0, t_iv=[0.0, 25.0, True, True], rho0=-1.5, rho_opt=0.5,
                        rho_max=0.45, r=0.1, g0=3.0, ginf=0.3)
        funnels.append(f)
    nrelax = sum(f["relaxed"] for f in funnels)
    check = {
        "scenario": {"name": "rooms", "file": "specs/rooms.yaml",
                     "description": f"Sec. V-A: circular building with N = {n} rooms, heaters, ring couplings"},
        "parameters": {"N": float(n), "alpha": 0.05, "alpha_e": 0.008, "alpha_h": 0.12, "T_e": -20.0, "T_h": 55.0},
        "agents": agents,
        "graphs": {"task": task, "communication": [list(p) for p in comm], "coupling": coupling},
        "clusters": clusters,
        "cluster_graph": {"edges": [[0, 1], [1, 0]], "cyclic": True},
        "theorem": {"label": "thm:main", "satisfaction": "uniform strong",
                    "text": "The cluster interconnection graph is cyclic (I0 -> I1 -> I0), so Theorem thm:main "
                            "applies: every local contract must be uniformly strongly satisfied."},
        "conditions": _conditions({
            "cluster-graph-acyclic": ("not-applicable", "cyclic: I0 -> I1 -> I0; Theorem thm:main is used instead"),
            "funnel-intervals": ("relaxed", f"{nrelax} of {n} agents: rho(x0) = rho_opt, interval for rho_max empty"),
        }),
        "funnels": funnels,
        "diagnostics": diags,
        "summary": {"agents": n, "clusters": 2, "ok": True},
    }
    t = np.linspace(0.0, 25.0, k)
    T0 = np.where(odd, 21.0, 27.0)
    T0[0], T0[1] = 20.0, 25.5
    target = np.where(odd, 23.0, 29.0)
    rate = 0.25 + 0.05 * np.sin(ids)
    T = target[None, :] + (T0 - target)[None, :] * np.exp(-np.outer(t, rate))
    T += 0.05 * np.sin(np.outer(t, 0.7 + 0.01 * (ids % 7))) * np.exp(-0.1 * t)[:, None]
    g0 = np.array([f["gamma_0"] for f in funnels])
    gi = np.array([f["gamma_inf"] for f in funnels])
    ll = np.array([f["l"] for f in funnels])
    rmax = np.array([f["rho_max"] for f in funnels])
    gam = (g0 - gi)[None, :] * np.exp(-np.outer(t, ll)) + gi[None, :]
    lower = rmax[None, :] - gam
    frac = 0.35 + 0.25 * np.exp(-0.2 * t)[:, None] + 0.04 * np.cos(np.outer(t, 0.4 + 0.001 * ids))
    rho = rmax[None, :] - frac * gam
    rob = 0.14 + 0.5 * ((ids * 7919) % 1000) / 1000.0
    for i in fail:
        rho[k // 2:, i - 1] = lower[k // 2:, i - 1] - 0.2
        rob[i - 1] = -0.3
    u = np.clip(0.55 + 0.4 * np.exp(-np.outer(t, rate)) * np.sign(target - T0)[None, :], 0, 1)
    traj = {"t": t, "x": T, "u": u, "agent_ids": ids.astype(np.int64), "rho_psi": rho,
            "funnel_lower": lower, "funnel_upper": np.broadcast_to(rmax, lower.shape).copy(),
            "u_slices": np.stack([ids - 1, ids], axis=1).astype(np.int64)}
    margin = np.minimum(rho - lower, rmax[None, :] - rho).min(axis=0)
    vagents = []
    for idx, i in enumerate(ids.tolist()):
        f = funnels[idx]
        sat = i not in fail
        vagents.append({"id": i, "task": task_txt[idx], "state": ["T"], "slice": [idx, idx + 1],
                        "robustness": float(rob[idx]), "funnel_margin": float(margin[idx]), "r": f["r"],
                        "funnel": {k2: f[k2] for k2 in ("t_star", "rho_max", "r", "gamma_0", "gamma_inf", "l")},
                        "satisfied": sat, "left_funnel_at": None if sat else float(t[k // 2])})
    worst = int(np.argmin(rob))
    nsat = n - len(fail)
    verdict = {
        "summary": {"satisfied": nsat, "total": n, "all_satisfied": nsat == n,
                    "min_robustness": float(rob[worst]), "min_robustness_agent": int(ids[worst]),
                    "min_funnel_margin": float(margin.min()), "solver": _solver(1800 + n // 10, 2.1 * n / 1000),
                    "horizon": 25.0, "samples": k},
        "agents": vagents,
        "warnings": [f"{nrelax} relaxed funnels (rho_max above rho_opt): outside the hypotheses of "
                     "Theorem thm:main; satisfaction established by simulation and STL monitor"],
        "events": ["t=0: start BDF with Jacobian sparsity from the graphs", "t=25: reached the horizon"],
    }
    return check, verdict, traj


# --------------------------------------------------------------------------- robots
GOALS = {3: (14.0, 7.0), 4: (14.0, 7.5)}


def robots_result(k: int = 600):
    """Sec. V-B: 5 omnidirectional robots, clusters {1,2,3}, {4,5}, cyclic cluster graph."""
    ids = [1, 2, 3, 4, 5]
    x0 = {1: (2, 2, -math.pi / 4), 2: (4, 0, 0), 3: (6, 2, math.pi / 4), 4: (8, 0, 0), 5: (10, 2, -math.pi / 4)}
    ends = {1: (13.1, 7.6), 2: (13.4, 6.6), 3: GOALS[3], 4: GOALS[4], 5: (13.3, 8.3)}
    tasks = {
        1: "F[0,40] G[0,20] (norm(p[1] - p[2]) <= 1 and norm(p[1] - p[3]) <= 1)",
        2: "F[0,40] G[0,20] (norm(p[2] - p[3]) <= 1 and abs(deg(theta[2]) - deg(theta[3])) <= 7.5)",
        3: "F[0,40] G[0,20] (norm(p[3] - [14, 7]) <= 0.1 and abs(deg(theta[3])) <= 7.5)",
        4: "F[0,40] G[0,20] (norm(p[4] - [14, 7.5]) <= 0.1 and abs(deg(theta[4])) <= 7.5)",
        5: "F[0,40] G[0,20] (norm(p[5] - p[4]) <= 1)",
    }
    agents = [{"id": i, "family": "robot", "state": ["p[0]", "p[1]", "theta"], "slice": [3 * (i - 1), 3 * i],
               "task": tasks[i], "cluster": 0 if i <= 3 else 1, "planar": True,
               "position": [3 * (i - 1), 3 * (i - 1) + 1]} for i in ids]
    task = [[1, 2], [1, 3], [2, 3], [5, 4]]
    comm = [[1, 2], [1, 3], [2, 3], [4, 5], [3, 4]]
    coupling = [[4, 2], [4, 3], [5, 3], [2, 4], [3, 4], [3, 5]]
    t = np.linspace(0.0, 60.0, k)
    s = 1.0 - np.exp(-t / 9.0)
    x = np.zeros((k, 15))
    for i in ids:
        a, b = np.array(x0[i][:2]), np.array(ends[i])
        d = b - a
        nrm = np.array([-d[1], d[0]]) / np.linalg.norm(d)
        bump = (0.8 if i % 2 else -0.6) * np.sin(np.pi * s)
        p = a[None, :] + s[:, None] * d[None, :] + bump[:, None] * nrm[None, :]
        x[:, 3 * (i - 1)] = p[:, 0]
        x[:, 3 * (i - 1) + 1] = p[:, 1]
        x[:, 3 * (i - 1) + 2] = x0[i][2] * np.exp(-t / 6.0) + 0.25 * np.sin(np.pi * s) * (1 if i % 2 else -1)
    u = np.zeros((k, 15))
    for i in ids:
        for w in range(3):
            u[:, 3 * (i - 1) + w] = (4 - w) * np.exp(-t / 7.0) * np.cos(0.3 * t + w) + 0.2 * np.sin(0.1 * t * (w + 1))
    funnels = []
    for i in ids:
        rho_opt = 1.0 if i in (1, 5) else (0.1 if i in (3, 4) else 1.0)
        rho0 = {1: -4.0, 2: -1.5, 3: -9.0, 4: -6.0, 5: -1.0}[i]
        rho_max = 0.9 * rho_opt
        r = 0.3 * rho_max
        funnels.append(_funnel(i, t_star=30.0, t_iv=[0.0, 40.0, True, True], rho0=rho0, rho_opt=rho_opt,
                               rho_max=rho_max, r=r, g0=rho_max - rho0 + 1.0, ginf=0.5 * (rho_max - r)))
    check = {
        "scenario": {"name": "robots", "file": "specs/robots.yaml",
                     "description": "Sec. V-B: five omnidirectional robots with collision-avoidance couplings"},
        "parameters": {"R": 0.02, "L": 0.2, "k": 0.1},
        "agents": agents,
        "graphs": {"task": task, "communication": comm, "coupling": coupling},
        "clusters": [[1, 2, 3], [4, 5]],
        "cluster_graph": {"edges": [[0, 1], [1, 0]], "cyclic": True},
        "theorem": {"label": "thm:main", "satisfaction": "uniform strong",
                    "text": "Couplings 2<->4, 3<->4 and 3->5 make the cluster graph cyclic; Theorem thm:main applies."},
        "conditions": _conditions({"cluster-graph-acyclic": ("not-applicable", "cyclic: I0 -> I1 -> I0")}),
        "funnels": funnels,
        "diagnostics": [{"code": "smoothed-abs", "severity": "note",
                         "message": "|s| smoothed as sqrt(s^2 + 1e-4) for the controller",
                         "file": "specs/robots.yaml", "line": 30, "column": 11, "hint": None}],
        "summary": {"agents": 5, "clusters": 2, "ok": True},
    }
    rho_cols, lo_cols, up_cols, vag = [], [], [], []
    for f in funnels:
        g = _gamma(f["gamma_0"], f["gamma_inf"], f["l"], t)
        rho = f["rho_max"] - g * (0.45 + 0.2 * np.exp(-t / 10) * np.cos(0.2 * t))
        rho_cols.append(rho)
        lo_cols.append(f["rho_max"] - g)
        up_cols.append(np.full(k, f["rho_max"]))
    rho_psi = np.stack(rho_cols, 1)
    lower = np.stack(lo_cols, 1)
    upper = np.stack(up_cols, 1)
    rob = [0.41, 0.36, 0.031, 0.027, 0.44]
    for n_, f in enumerate(funnels):
        i = f["id"]
        vag.append({"id": i, "task": tasks[i], "state": agents[n_]["state"], "slice": agents[n_]["slice"],
                    "robustness": rob[n_], "funnel_margin": float(min((rho_psi[:, n_] - lower[:, n_]).min(),
                                                                      (upper[:, n_] - rho_psi[:, n_]).min())),
                    "r": f["r"],
                    "funnel": {kk: f[kk] for kk in ("t_star", "rho_max", "r", "gamma_0", "gamma_inf", "l")},
                    "satisfied": True, "left_funnel_at": None})
    verdict = {"summary": {"satisfied": 5, "total": 5, "all_satisfied": True, "min_robustness": 0.027,
                           "min_robustness_agent": 4, "min_funnel_margin": float(min(a["funnel_margin"] for a in vag)),
                           "solver": _solver(640, 0.35), "horizon": 60.0, "samples": k},
               "agents": vag, "warnings": [], "events": []}
    traj = {"t": t, "x": x, "u": u, "agent_ids": np.array(ids, dtype=np.int64), "rho_psi": rho_psi,
            "funnel_lower": lower, "funnel_upper": upper,
            "u_slices": np.array([[3 * (i - 1), 3 * i] for i in ids], dtype=np.int64)}
    return check, verdict, traj


# --------------------------------------------------------------------------- example 1
def example1_check():
    """Example eg2: three agents, clusters {1,2}, {3}; check only (no simulation)."""
    tasks = {1: "G[0,10] (norm(x[1] - x[2]) <= 3)", 2: "F[5,10] (norm(x[2] - [50, 20]) <= 5)",
             3: "G[0,10] (norm(x[3] - [20, 80]) <= 10)"}
    agents = [{"id": i, "family": "point", "state": ["x[0]", "x[1]"], "slice": [2 * (i - 1), 2 * i],
               "task": tasks[i], "cluster": 0 if i < 3 else 1, "planar": True, "position": [2 * (i - 1), 2 * i - 1]}
              for i in (1, 2, 3)]
    funnels = [
        _funnel(1, t_star=0.0, t_iv=[0.0, 0.0, True, True], rho0=1.0, rho_opt=3.0, rho_max=2.5, r=0.5,
                g0=1.9, ginf=1.0),
        _funnel(2, t_star=8.0, t_iv=[5.0, 10.0, True, True], rho0=-40.0, rho_opt=5.0, rho_max=4.5, r=1.0,
                g0=46.0, ginf=2.0),
        _funnel(3, t_star=0.0, t_iv=[0.0, 0.0, True, True], rho0=4.0, rho_opt=10.0, rho_max=9.0, r=2.0,
                g0=6.0, ginf=3.0),
    ]
    for f in funnels:
        if f["t_star"] == 0.0:
            f["l"] = 0.2
            f["intervals"]["gamma_0"] = [f["rho_max"] - f["rho0"], f["rho_max"] - f["r"], False, True]
            f["intervals"]["l"] = [0.0, math.inf, True, False]
    return {
        "scenario": {"name": "example1", "file": "specs/example1.yaml",
                     "description": "Example eg2 of the paper: three agents, clusters {1,2} and {3}"},
        "parameters": {},
        "agents": agents,
        "graphs": {"task": [[1, 2]], "communication": [[1, 2], [2, 3]], "coupling": [[3, 2], [1, 3]]},
        "clusters": [[1, 2], [3]],
        "cluster_graph": {"edges": [[1, 0], [0, 1]], "cyclic": True},
        "theorem": {"label": "thm:main", "satisfaction": "uniform strong",
                    "text": "Couplings 3->2 and 1->3 connect the clusters both ways; Theorem thm:main applies."},
        "conditions": _conditions({"cluster-graph-acyclic": ("not-applicable", "cyclic"),
                                   "g-full-rank": ("violated", "agent 3: g(x) = 0 at x = [0, 0]")}),
        "funnels": funnels,
        "diagnostics": [{"code": "g-singular", "severity": "warning",
                         "message": "agent 3: g g^T is singular at the origin",
                         "file": "specs/example1.yaml", "line": 18, "column": 5,
                         "hint": "use a full-rank input matrix"}],
        "summary": {"agents": 3, "clusters": 2, "ok": False},
    }


# --------------------------------------------------------------------------- browser
CHROMIUM_FLAGS = ("--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                  "--disable-background-networking", "--disable-component-update", "--disable-sync")


def chromium_paths() -> tuple[str | None, str | None]:
    browser = next((p for p in (shutil.which("chromium"), shutil.which("chromium-browser"), "/usr/bin/chromium")
                    if p and os.path.exists(p)), None)
    driver = next((p for p in (shutil.which("chromedriver"), "/usr/bin/chromedriver")
                   if p and os.path.exists(p)), None)
    return browser, driver


def browser_missing_reason() -> str | None:
    browser, driver = chromium_paths()
    if not browser or not driver:
        return ("headless Chromium not installed: apt-get install -y chromium chromium-driver "
                "(the CI installs it)")
    try:
        import selenium  # noqa: F401
    except ImportError:
        return "selenium not installed: pip install selenium (test extra)"
    return None


def start_browser(width: int = 1360, height: int = 1000):
    """A selenium Chrome driver with a fresh profile; caller quits it (and removes
    ``driver._stlagc_profile``)."""
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    browser, driver_path = chromium_paths()
    os.environ.setdefault("SE_AVOID_STATS", "true")
    profile = tempfile.mkdtemp(prefix="stlagc-chromium-")
    opts = webdriver.ChromeOptions()
    opts.binary_location = browser
    for flag in CHROMIUM_FLAGS:
        opts.add_argument(flag)
    opts.add_argument(f"--user-data-dir={profile}")
    opts.add_argument(f"--window-size={width},{height}")
    opts.set_capability("goog:loggingPrefs", {"browser": "ALL", "performance": "ALL"})
    drv = webdriver.Chrome(service=Service(driver_path), options=opts)
    drv._stlagc_profile = profile
    return drv


def stop_browser(drv) -> None:
    try:
        drv.quit()
    finally:
        shutil.rmtree(getattr(drv, "_stlagc_profile", ""), ignore_errors=True)


def network_requests(drv) -> list[str]:
    """URLs the page requested (from the performance log), other than file: and data:."""
    import json

    urls = []
    for entry in drv.get_log("performance"):
        msg = json.loads(entry["message"])["message"]
        if msg.get("method") == "Network.requestWillBeSent":
            url = msg["params"]["request"]["url"]
            if not url.startswith(("file:", "data:", "about:")):
                urls.append(url)
    return urls


def open_report(drv, path: Path, wait_s: float = 10.0) -> tuple[list, list]:
    """Load a report file, wait until its script says it is ready; return the console's
    SEVERE/ERROR entries and every network request the page made (both should be empty)."""
    drv.get("about:blank")
    drv.get_log("browser")
    drv.get_log("performance")
    drv.get(path.as_uri())
    for _ in range(int(wait_s / 0.05)):
        if drv.execute_script("return !!(window.stlagcReport && window.stlagcReport.ready)"):
            break
        time.sleep(0.05)
    severe = [e for e in drv.get_log("browser") if e["level"] in ("SEVERE", "ERROR")]
    return severe, network_requests(drv)


def full_screenshot(drv, path: Path, max_height: int = 16000) -> Path:
    """A PNG of the whole page (not just the viewport)."""
    import base64

    h = min(int(drv.execute_script("return document.documentElement.scrollHeight")), max_height)
    w = int(drv.execute_script("return document.documentElement.scrollWidth"))
    shot = drv.execute_cdp_cmd("Page.captureScreenshot", {
        "format": "png", "captureBeyondViewport": True,
        "clip": {"x": 0, "y": 0, "width": w, "height": h, "scale": 1}})
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(base64.b64decode(shot["data"]))
    return path


# --------------------------------------------------------------------------- swarm
def swarm_result(n: int = 2000, k: int = 200, group: int = 5):
    """Many planar robots in chains of ``group`` (one cluster each), couplings only forward
    between consecutive clusters: an acyclic cluster graph (Theorem thm:main_dag, weak)."""
    ids = np.arange(1, n + 1)
    cl = (ids - 1) // group
    agents = [{"id": int(i), "family": "robot", "state": ["p[0]", "p[1]", "theta"], "slice": [3 * (i - 1), 3 * i],
               "task": (f"G[0,10] (norm(p[{i}] - p[{i + 1}]) <= 1)" if i % group else
                        f"F[0,20] (norm(p[{i}] - [{i % 97}, {i % 89}]) <= 0.5)"),
               "cluster": int(cl[i - 1]), "planar": True, "position": [3 * (i - 1), 3 * (i - 1) + 1]}
              for i in ids.tolist()]
    task = [[int(i), int(i + 1)] for i in ids.tolist() if i % group]
    coupling = [[int(i), int(i + group)] for i in ids.tolist() if i + group <= n and i % group == 0]
    comm = task + [[a, b] for a, b in coupling]
    nclusters = int(cl.max()) + 1
    clusters = [ids[cl == c].tolist() for c in range(nclusters)]
    cedges = [[c, c + 1] for c in range(nclusters - 1)]
    funnels = [_funnel(int(i), t_star=5.0, t_iv=[0.0, 20.0, True, True], rho0=-3.0, rho_opt=1.0, rho_max=0.8,
                       r=0.2, g0=4.5, ginf=0.4) for i in ids.tolist()]
    check = {
        "scenario": {"name": "swarm", "file": "specs/swarm.yaml", "description": f"{n} robots in chains of {group}"},
        "parameters": {"N": float(n)}, "agents": agents,
        "graphs": {"task": task, "communication": comm, "coupling": coupling},
        "clusters": clusters, "cluster_graph": {"edges": cedges, "cyclic": False},
        "theorem": {"label": "thm:main_dag", "satisfaction": "weak",
                    "text": "The cluster interconnection graph is a DAG: weak satisfaction suffices (thm:main_dag)."},
        "conditions": _conditions({}), "funnels": funnels, "diagnostics": [],
        "summary": {"agents": n, "clusters": nclusters, "ok": True},
    }
    t = np.linspace(0, 20, k)
    s = 1 - np.exp(-t / 4)
    x = np.zeros((k, 3 * n))
    x0 = np.stack([(ids % 50) * 2.0, (ids // 50) * 2.0], 1)
    x1 = x0 + np.stack([np.cos(ids), np.sin(ids)], 1)
    x[:, 0::3] = x0[:, 0] + s[:, None] * (x1[:, 0] - x0[:, 0])
    x[:, 1::3] = x0[:, 1] + s[:, None] * (x1[:, 1] - x0[:, 1])
    x[:, 2::3] = np.outer(1 - s, np.sin(ids))
    u = np.gradient(x, t, axis=0)
    g = _gamma(4.5, 0.4, funnels[0]["l"], t)
    lower = np.repeat((0.8 - g)[:, None], n, 1)
    rho = 0.8 - np.outer(g, 0.4 + 0.2 * np.sin(ids) ** 2)
    rob = 0.1 + 0.3 * np.sin(ids) ** 2
    verdict = {"summary": {"satisfied": n, "total": n, "all_satisfied": True, "min_robustness": float(rob.min()),
                           "min_robustness_agent": int(ids[np.argmin(rob)]), "min_funnel_margin": 0.05,
                           "solver": _solver(900, 3.0), "horizon": 20.0, "samples": k},
               "agents": [{"id": int(i), "task": agents[i - 1]["task"], "state": agents[i - 1]["state"],
                           "slice": agents[i - 1]["slice"], "robustness": float(rob[i - 1]), "funnel_margin": 0.05,
                           "r": 0.2, "funnel": {kk: funnels[i - 1][kk] for kk in
                                                ("t_star", "rho_max", "r", "gamma_0", "gamma_inf", "l")},
                           "satisfied": True, "left_funnel_at": None} for i in ids.tolist()],
               "warnings": [], "events": []}
    traj = {"t": t, "x": x, "u": u, "agent_ids": ids, "rho_psi": rho, "funnel_lower": lower,
            "funnel_upper": np.full_like(lower, 0.8), "u_slices": np.stack([3 * (ids - 1), 3 * ids], 1)}
    return check, verdict, traj
