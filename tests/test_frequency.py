"""Exact frequency responses and refined margins, against python-control on the same loops."""

import json

import control
import numpy as np
import pytest

from vsps_toolbox.linear import linearize, loop_margins, loop_transfer, unit_controllers
from vsps_toolbox.linear.frequency import FrequencyResponse, default_grid, margins


def _evaluate(sys, w):
    """python-control's own evaluation (one linear solve per frequency)."""
    s = np.exp(1j * w * sys.dt) if sys.dt else 1j * w
    return np.array([np.atleast_2d(sys(x)) for x in s])


@pytest.mark.parametrize("dt", [0.0, 0.1])
def test_response_equals_python_controls_evaluation_also_with_a_defective_block(dt):
    """A chain of three identical lags (a Jordan block: an eigendecomposition is inaccurate
    there) and a lightly damped pair, MIMO, continuous and sampled."""
    lag3 = control.ss(control.tf([1.0], [0.5, 1.0]) ** 3)
    pair = control.ss(control.tf([1.0, 0.3], [1.0, 0.02, 4.0]))
    G = control.append(lag3, pair)
    G = control.ss(G.A, G.B + 0.1, G.C, G.D + 0.05)
    if dt:
        G = control.sample_system(G, dt)
    w = np.logspace(-3, np.log10(np.pi / dt) if dt else 2, 300)
    ours = FrequencyResponse(G)(w)
    ref = _evaluate(G, w)
    assert ours.shape == (300, 2, 2)
    assert np.max(np.abs(ours - ref) / np.abs(ref).max(axis=(1, 2))[:, None, None]) < 1e-11


SMALL_LOOPS = [control.tf([2.0], [1, 1, 0]), control.tf([4.0], [1, 2, 3, 1]),
               control.tf([10.0], [1, 3, 3, 1]), control.tf([3.0, 1.0], [1.0, 2.0, 2.0, 0.5, 0.0]),
               control.tf([0.8], [1.0, 0.6, 1.0]) * control.tf([1.0], [0.2, 1.0])]


@pytest.mark.parametrize("L", SMALL_LOOPS)
def test_margins_equal_python_controls_polynomial_method_on_low_order_loops(L):
    """Where python-control's polynomial method is accurate (a few states), the refined
    margins and crossovers agree within 1e-6 relative; the disk margin agrees with
    python-control's disk_margins on a dense grid (ours is the refined maximum: not larger)."""
    m = margins(control.ss(L))
    gm, pm, sm, wpc, wgc, wsm = control.stability_margins(L, method="poly")
    if np.isfinite(gm):
        assert m.gm == pytest.approx(gm, rel=1e-6)
        assert m.wpc == pytest.approx(wpc, rel=1e-6)
    else:
        assert m.gm == np.inf
    assert m.pm_deg == pytest.approx(pm, rel=1e-6)
    assert m.wgc == pytest.approx(wgc, rel=1e-6)
    assert m.sm == pytest.approx(sm, rel=1e-6)
    w = np.linspace(0.98 * m.wdisk, 1.02 * m.wdisk, 20001)
    dm = np.min(control.disk_margins(L, w, skew=0.0)[0])
    assert m.disk <= dm * (1 + 1e-12)
    assert m.disk == pytest.approx(dm, rel=1e-6)


def test_discrete_margins_equal_python_control():
    L = control.sample_system(control.tf([1.0], [1.0, 1.0, 0.0]), 0.1)
    m = margins(control.ss(L))
    gm, pm, sm, wpc, wgc, wsm = control.stability_margins(L, method="poly")
    assert (m.gm, m.pm_deg, m.wpc, m.wgc) == pytest.approx((gm, pm, wpc, wgc), rel=1e-6)


def test_stability_margin_counts_the_approach_at_high_frequency():
    """python-control's polynomial method reports the smallest *stationary* |1 + L|; where
    |1 + L| falls towards 1 as the frequency grows, the infimum is that limit, which ours
    (the smallest value over the frequency range) reports: this is where the two differ."""
    L = control.tf([0.5, 1.0], [1.0, 0.2, 1.0, 0.1, 0.01])
    m = margins(control.ss(L))
    _, _, sm_poly, *_ = control.stability_margins(L, method="poly")
    w = np.logspace(-4, 3, 20000)
    assert m.sm == pytest.approx(np.min(np.abs(1 + _evaluate(control.ss(L), w).ravel())), rel=1e-6)
    assert m.sm < sm_poly


@pytest.fixture(scope="module")
def plant_loops():
    from vsps_toolbox.cases import ieee24

    loops = {}
    for kind, controller in (("fsps", "governor"), ("vsps", "vic"), ("vsps", "ampc")):
        case = ieee24(kind, controller)
        lin = linearize(case.plant)
        ctr = unit_controllers(case.plant, case.controllers)
        for channel in ("G_ref[1]", "P_ref[1]"):
            if any(channel in c.output_labels for c in ctr):
                loops[f"{kind}-{controller}-{channel}"] = loop_transfer(lin, ctr, channel)
    return loops


def _check_grid(L, m):
    """python-control's grid for a loop: 4,000 points log-spaced over the whole range (any
    other minimum or crossing shows there) and 4,001 points within 1 % of each frequency our
    margins name (their resolution: a 40,000-point global grid's, ten times finer)."""
    top = np.log10(np.pi / L.dt) if L.dt else 3.0
    parts = [np.logspace(-4, top, 4000)]
    for wk in (m.wc, m.wpc, m.wsm, m.wdisk):
        if np.isfinite(wk) and wk > 0:
            parts.append(np.linspace(0.99 * wk, min(1.01 * wk, 10 ** top), 4001))
    return np.unique(np.concatenate(parts))


@pytest.mark.slow
def test_plant_loop_margins_hold_on_python_controls_own_evaluation(plant_loops):
    """On the test system's loops (24 to 49 states, continuous and discrete): at each refined
    frequency, python-control's evaluation of the same loop confirms the margin (|L| = 1 at
    the gain crossover, L real and negative at the phase crossover, the gain margin its
    inverse magnitude, the stability margin |1 + L|); the stability and disk margins are not
    above python-control's on a dense grid (ours are refined minima; to 1e-9 relative, where
    a grid point falls on the minimum the bounded minimization's own tolerance, xatol 1e-7 of
    the frequency, decides) and within that grid's resolution of them."""
    assert len(plant_loops) == 5
    for name, L in plant_loops.items():
        m = loop_margins(L)
        if np.isfinite(m.wc):
            assert abs(abs(_evaluate(L, np.array([m.wc]))[0, 0, 0]) - 1) < 1e-9, name
        if np.isfinite(m.wpc):
            v = _evaluate(L, np.array([m.wpc]))[0, 0, 0]
            assert v.real < 0 and abs(v.imag) < 1e-9 * abs(v), name
            assert m.gm_db == pytest.approx(-20 * np.log10(abs(v)), abs=1e-9), name
        v = _evaluate(L, np.array([m.wsm]))[0, 0, 0]
        assert m.sm == pytest.approx(abs(1 + v), rel=1e-9), name
        w = _check_grid(L, m)
        resp = np.asarray(control.frequency_response(L, w).complex).ravel()
        sm_grid = np.min(np.abs(1 + resp))
        assert m.sm <= sm_grid * (1 + 1e-9) and m.sm == pytest.approx(sm_grid, rel=1e-4), name
        dm_grid = np.min(control.disk_margins(L, w, skew=0.0)[0])
        assert m.disk <= dm_grid * (1 + 1e-9) and m.disk == pytest.approx(dm_grid, rel=1e-4), name


@pytest.mark.slow
def test_plant_loop_margins_agree_with_python_controls_stability_margins(plant_loops):
    """python-control's own stability_margins on the same loops' dense frequency data (its
    interpolating FRD; the polynomial method is not accurate for forty states): the gain and
    phase margins agree within 1e-4 relative, the size of the interpolation's error."""
    for name, L in plant_loops.items():
        m = loop_margins(L)
        w = _check_grid(L, m)
        frd = control.frd(np.asarray(control.frequency_response(L, w).complex).ravel(), w)
        gm, pm, *_ = control.stability_margins(frd)
        if np.isfinite(gm):
            assert m.gm_db == pytest.approx(20 * np.log10(gm), rel=1e-4, abs=1e-6), name
        assert (m.pm_deg == np.inf and not np.isfinite(pm)) or m.pm_deg == pytest.approx(pm, rel=1e-4), name


def test_default_grid_resolves_lightly_damped_modes():
    G = control.ss(control.tf([1.0], [1.0, 2e-4 * 7.0, 49.0]))  # zeta = 1e-4 at 7 rad/s
    w = default_grid(FrequencyResponse(G))
    assert np.sum((w > 6.3) & (w < 7.7)) >= 40
    m = margins(G * 0.5)  # |L| peaks at 0.5/(2 zeta 49) = 51: the crossovers sit on the peak
    assert np.isfinite(m.wgc) and 6.9 < m.wgc < 7.1


# --- the sweep store: results survive, resume, and do not depend on how they were computed ---

def _points():
    from vsps_toolbox.linear import grid_points

    return grid_points([0.75, 0.85, 0.95], [0.9, 1.0, 1.1])


def test_store_resumes_without_recomputing_and_gives_the_same_results(tmp_path, stock, monkeypatch):
    import importlib

    from vsps_toolbox.cases import ieee24_grid
    from vsps_toolbox.controllers import analysis_controllers
    from vsps_toolbox.linear import sweep

    sweep_module = importlib.import_module("vsps_toolbox.linear.sweep")

    pts = _points()
    plain = sweep(stock, pts, ieee24_grid(), analysis_controllers, progress=False)
    first = sweep(stock, pts[:4] + pts[4:], ieee24_grid(), analysis_controllers, progress=False,
                  store=tmp_path / "s", chunk_size=2)
    assert first.to_json() == plain.to_json()
    chunks = sorted((tmp_path / "s").glob("chunk-*.jsonl"))
    assert len(chunks) == 5  # 9 results in chunks of 2, the last partial
    # an interrupted run: drop the last three chunks, resume: only their points are computed
    for c in chunks[2:]:
        c.unlink()
    calls = []
    real = sweep_module.analyze_point
    monkeypatch.setattr(sweep_module, "analyze_point",
                        lambda *a: calls.append(a[1]) or real(*a))
    again = sweep(stock, pts, ieee24_grid(), analysis_controllers, progress=False,
                  store=tmp_path / "s", chunk_size=2)
    assert calls == pts[4:]
    assert again.to_json() == plain.to_json()


def test_store_refuses_another_sweeps_folder(tmp_path, stock):
    from vsps_toolbox.cases import ieee24_grid
    from vsps_toolbox.controllers import analysis_controllers
    from vsps_toolbox.errors import ParameterError
    from vsps_toolbox.linear import grid_points, sweep

    sweep(stock, grid_points([0.8]), ieee24_grid(), analysis_controllers, progress=False,
          store=tmp_path / "s")
    with pytest.raises(ParameterError, match="another sweep"):
        sweep(stock, grid_points([0.9]), ieee24_grid(), analysis_controllers, progress=False,
              store=tmp_path / "s")


@pytest.mark.slow
@pytest.mark.parallel
def test_sweep_is_the_same_serial_on_two_processes_and_on_dask(tmp_path, stock):
    from concurrent.futures import ProcessPoolExecutor

    from vsps_toolbox.cases import ieee24_grid
    from vsps_toolbox.controllers import analysis_controllers
    from vsps_toolbox.linear import sweep

    pts = _points()
    serial = sweep(stock, pts, ieee24_grid(), analysis_controllers, progress=False).to_json()
    with ProcessPoolExecutor(2) as ex:  # one point per task, then three
        pool = sweep(stock, pts, ieee24_grid(), analysis_controllers, executor=ex, progress=False,
                     store=tmp_path / "pool", batch_size=1).to_json()
        batched = sweep(stock, pts, ieee24_grid(), analysis_controllers, executor=ex,
                        progress=False, batch_size=3).to_json()
    assert batched == serial
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster, distributed.Client(cluster) as c:
        dask = sweep(stock, pts, ieee24_grid(), analysis_controllers, executor=c,
                     progress=False).to_json()
    assert pool == serial
    assert dask == serial


@pytest.mark.slow
@pytest.mark.parallel
def test_a_killed_sweep_resumes(tmp_path):
    """A sweep killed (SIGKILL) mid-way by its own process resumes from its store; the result
    equals an uninterrupted run's."""
    import subprocess
    import sys
    import time

    script = tmp_path / "run.py"
    script.write_text(
        "import sys\n"
        "from vsps_toolbox import load_unit\n"
        "from vsps_toolbox.cases import ieee24_grid\n"
        "from vsps_toolbox.controllers import analysis_controllers\n"
        "from vsps_toolbox.linear import grid_points, sweep\n"
        "pts = grid_points([0.72, 0.76, 0.8, 0.84, 0.88, 0.92, 0.96, 1.0], [0.9, 1.0, 1.1])\n"
        "res = sweep(load_unit('paper-250MW'), pts, ieee24_grid(), analysis_controllers,\n"
        "            progress=False, store=sys.argv[1], chunk_size=2)\n"
        "open(sys.argv[2], 'w').write(res.to_json())\n")
    store = tmp_path / "store"
    proc = subprocess.Popen([sys.executable, str(script), str(store), str(tmp_path / "a.json")])
    deadline = time.time() + 120
    while len(list(store.glob("chunk-*.jsonl"))) < 3 and time.time() < deadline:
        time.sleep(0.05)
    proc.kill()
    proc.wait()
    kept = len(list(store.glob("chunk-*.jsonl")))
    assert 3 <= kept < 12  # killed mid-way (24 points in chunks of 2)
    subprocess.run([sys.executable, str(script), str(store), str(tmp_path / "resumed.json")],
                   check=True, timeout=300)
    subprocess.run([sys.executable, str(script), str(tmp_path / "fresh"), str(tmp_path / "b.json")],
                   check=True, timeout=300)
    assert (tmp_path / "resumed.json").read_text() == (tmp_path / "b.json").read_text()


def _synthetic_sweep(n_power, n_speed):
    """A sweep's results without computing them: no steady state at high power and low speed,
    unstable closed loops past a line, a phase margin that varies smoothly."""
    from vsps_toolbox.linear import SweepResult

    results = []
    for p in np.linspace(0.7, 1.0, n_power):
        for w in np.linspace(0.85, 1.15, n_speed):
            point = {"power": float(p), "omega_r": float(w), "head": 1.0, "units_online": 2,
                     "kind": "vsps"}
            if p > 0.9 and w < 0.95:
                results.append({"point": point, "ok": False, "error": "no steady state"})
                continue
            stable = p + (w - 0.85) < 1.15
            re = -0.1 if stable else 0.05
            results.append({"point": point, "ok": True, "closed_loop_stable": stable,
                            "modes": [{"real": re, "imag": 0.2 + w, "damping": 0.3,
                                       "frequency_hz": 0.1, "dominant_states": ["x"]}],
                            "margins": {"G_ref[1]": {"gm_db": 10.0, "pm_deg": 60 * (1.1 - p) + 10 * w,
                                                     "sm": 0.5, "disk": 0.7, "wc": 0.2}},
                            "dcgain": -0.01, "omega_r_used": float(w), "speed_limited": False,
                            "bode": {"mag": [1.0], "phase_deg": [0.0]}})
    return SweepResult(results)


def test_maps_of_ten_thousand_points_are_regions_with_a_stability_boundary():
    from vsps_toolbox.plotting import plot_margin_map, plot_pole_migration

    res = _synthetic_sweep(100, 100)
    fig = plot_margin_map(res, "G_ref[1]", "pm_deg")
    ax = fig.axes[0]
    assert not ax.texts  # no per-cell labels at 10^4 points
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert labels == ["no steady state", "unstable closed loop", "stability boundary"]
    six = _synthetic_sweep(6, 6)
    small = plot_margin_map(six, "G_ref[1]", "pm_deg").axes[0]
    assert len(small.texts) == sum(r["ok"] and r["closed_loop_stable"] for r in six.results)
    poles = plot_pole_migration(res, xlim=None)
    n_unstable = sum(r["ok"] and not r["closed_loop_stable"] for r in res.results)
    assert f"of {sum(r['ok'] for r in res.results)} points" in poles.axes[0].get_title()
    assert len(poles.axes[0].lines) >= 400 and len(poles.axes[0].lines) <= 400 + n_unstable + 1


def test_connect_equals_python_controls_interconnect_on_the_test_systems_loops():
    """The exact array interconnection gives python-control's interconnect's closed loop and
    loops (which it linearizes numerically: agreement to its finite differences' accuracy),
    with the same state order and names."""
    from vsps_toolbox.cases import ieee24
    from vsps_toolbox.linear import closed_loop
    from vsps_toolbox.linear.loops import _on_common_timebase

    for kind, controller in (("fsps", "governor"), ("vsps", "vic"), ("vsps", "ampc")):
        case = ieee24(kind, controller)
        lin, ctr = _on_common_timebase(linearize(case.plant),
                                       unit_controllers(case.plant, case.controllers))
        ours = closed_loop(lin, ctr, ["P_load"], ["omega_pcc"])
        ref = control.interconnect([lin, *ctr], inplist=["P_load"], outlist=["omega_pcc"],
                                   inputs=["P_load"], outputs=["omega_pcc"], check_unused=False)
        for a, b in ((ours.A, ref.A), (ours.B, ref.B), (ours.C, ref.C), (ours.D, ref.D)):
            assert np.allclose(a, b, rtol=1e-6, atol=1e-8 * max(1.0, np.abs(b).max()))
        assert ours.state_labels == [*lin.state_labels, *(x for c in ctr for x in c.state_labels)]
        assert len(ref.state_labels) == len(ours.state_labels)
        assert ours.dt == ref.dt


def _blas_threads_now() -> list[int]:
    from threadpoolctl import threadpool_info

    return sorted({i["num_threads"] for i in threadpool_info() if i["user_api"] == "blas"})


def _blas_threads_inside_a_point() -> tuple[list[int], list[int]]:
    """BLAS threads while a point is analyzed (seen by its controller factory) and after."""
    from vsps_toolbox import load_unit
    from vsps_toolbox.cases import ieee24_grid
    from vsps_toolbox.controllers import analysis_controllers
    from vsps_toolbox.linear import AnalysisPoint, analyze_point

    seen = []

    def factory(plant, point):
        seen.append(_blas_threads_now())
        return analysis_controllers(plant, point)

    r = analyze_point(load_unit("paper-250MW"), AnalysisPoint(power=0.8), ieee24_grid(), factory)
    assert r["ok"]
    return seen[0], _blas_threads_now()


@pytest.mark.parallel
def test_a_point_runs_blas_on_one_thread_and_restores_the_callers_setting():
    """A point's matrices are small: BLAS runs on one thread while it is analyzed (a
    multithreaded BLAS slowed a point from 3.9 to 6.4 ms, and workers on the same cores each
    running one slowed each other several times over), in the user's process and in a
    worker; afterwards the process's own setting is back."""
    from concurrent.futures import ProcessPoolExecutor

    from threadpoolctl import threadpool_limits

    with threadpool_limits(2, user_api="blas"):
        before = _blas_threads_now()
        inside, after = _blas_threads_inside_a_point()
        assert inside == [1]
        assert after == before
    with ProcessPoolExecutor(2) as ex:
        assert ex.submit(_blas_threads_inside_a_point).result()[0] == [1]


def test_connect_keeps_every_feedthrough_of_an_algebraic_loop():
    """Feedthrough from the external input to a fed-back output and through the controller
    (an algebraic loop): the closed loop equals python-control's interconnect and the hand
    algebra (x' = a x + b u + e d, y = c x + f d, u = -k y: u = -k (c x + f d))."""
    from vsps_toolbox.linear.loops import connect

    a, b, e, c, f, k = -1.0, 2.0, 0.5, 1.5, 0.7, 0.4
    plant = control.ss([[a]], [[b, e]], [[c]], [[0.0, f]], inputs=["u", "d"], outputs=["y"],
                       states=["x"])
    gain = control.ss([], [], [], [[-k]], inputs=["y"], outputs=["u"])
    ours = connect([plant, gain], ["d"], ["y", "u"])
    ref = control.interconnect([plant, gain], inplist=["d"], outlist=["y", "u"], inputs=["d"],
                               outputs=["y", "u"])
    assert np.allclose(ours.A, [[a - b * k * c]]) and np.allclose(ours.B, [[e - b * k * f]])
    assert np.allclose(ours.C, [[c], [-k * c]]) and np.allclose(ours.D, [[f], [-k * f]])
    for x, y in ((ours.A, ref.A), (ours.B, ref.B), (ours.C, ref.C), (ours.D, ref.D)):
        assert np.allclose(x, y, rtol=1e-6)


def test_a_phase_crossover_at_the_nyquist_frequency_counts():
    """L(z) = 0.25 / (z + 0.5) is real and negative only at z = -1 (the Nyquist frequency):
    L = -0.5 there, so the gain margin is 2. python-control's polynomial method does not count
    a crossing at the Nyquist frequency (its gain margin is inf), although its stability
    margin, |1 + L| = 0.5 at pi/dt, shows the point."""
    L = control.tf([0.25], [1.0, 0.5], 0.1)
    m = margins(control.ss(L))
    assert m.gm == pytest.approx(2.0, rel=1e-12) and m.wpc == pytest.approx(np.pi / 0.1)
    gm_pc, _, sm_pc, *_ = control.stability_margins(L, method="poly")
    assert gm_pc == np.inf and sm_pc == pytest.approx(0.5) and m.sm == pytest.approx(0.5)


@pytest.mark.parametrize("kind,controller", [("vsps", "vic"), ("vsps", None), ("fsps", None),
                                             ("vsps", "ampc")])
def test_the_sweeps_mode_rows_equal_the_modes_one_by_one(kind, controller):
    """A sweep's rows come from one vectorized pass (participation of every eigenvalue,
    dominant states by one sort); they must be exactly what :func:`modes` and
    ``Mode.to_dict`` give, ties of identical units and a discrete loop included."""
    from vsps_toolbox.cases import ieee24
    from vsps_toolbox.linear import load_to_frequency, modes
    from vsps_toolbox.linear.modes import _mode_rows

    case = ieee24(kind, controller) if controller else ieee24(kind)
    cl = load_to_frequency(case.plant, case.controllers)
    every = modes(cl, upper_half=False)
    rows, eigen = _mode_rows(cl, participation=True)
    assert rows == [m.to_dict() for m in every if not m.eigenvalue.imag < -1e-12]
    assert eigen == [{"real": m.real, "imag": m.imag, "participation": m.participation}
                     for m in every]
    assert all(e["participation"] == {} for e in _mode_rows(cl, participation=False)[1])
    assert len({tuple(r["dominant_states"]) for r in rows}) > 3


@pytest.mark.slow
@pytest.mark.parallel
def test_vsps_analyze_workers_run_on_a_local_dask_cluster_with_the_serial_results(tmp_path):
    """``--workers N`` starts a Dask LocalCluster when Dask is installed (the test extras have
    it) and says so; its points equal the serial run's."""
    import subprocess
    import sys

    pytest.importorskip("distributed")
    args = [sys.executable, "-m", "vsps_toolbox.cli", "analyze", "paper-250MW", "--power",
            "0.75:0.95:3", "--speed", "0.9:1.1:2", "--json"]
    serial = subprocess.run([*args, str(tmp_path / "a.json")], capture_output=True, text=True,
                            timeout=300)
    dask = subprocess.run([*args, str(tmp_path / "b.json"), "--workers", "2"],
                          capture_output=True, text=True, timeout=300)
    assert serial.returncode == 0 and dask.returncode == 0, dask.stderr
    assert "Dask LocalCluster of 2 single-threaded processes" in dask.stdout
    assert "LocalCluster" not in serial.stdout
    a, b = (json.loads((tmp_path / f).read_text()) for f in ("a.json", "b.json"))
    assert a == b and len(a) == 6 and sum(r["ok"] for r in a) >= 4
