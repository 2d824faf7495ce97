"""Shared test fixtures: robot parameter files of several structures, BLAS threads, the C-kernel marker."""

from __future__ import annotations

import math
from functools import lru_cache
from pathlib import Path

import numpy as np
import pytest
from threadpoolctl import threadpool_limits


def pytest_configure(config):
    config.addinivalue_line("markers", "requires_c_kernel: the test needs the compiled C kernel and its closed "
                                       "loops (skipped under UDESMC_BACKEND=numpy or without a C compiler; a "
                                       "build that fails with a compiler present fails the test)")
    config.addinivalue_line("markers", "docs_site: the test reads the built documentation site (UDESMC_DOCS_HTML); "
                                       "CI runs it after building the site, the test legs deselect it")


@lru_cache(maxsize=None)
def _c_kernel_state() -> tuple[str, str] | None:
    """None if the compiled closed loops run for the default robot, else ("skip" or "fail", why).

    Skipped only when the C kernel is not asked for (``UDESMC_BACKEND=numpy``) or there is no C compiler;
    with a compiler, a kernel or closed loop that does not build is a failure, whatever the backend variable.
    """
    import os

    from udesmc.model import load, numeric
    from udesmc.sim import compiled

    if numeric.backend() == "numpy":
        return "skip", f"needs the compiled C kernel; this run uses the numpy backend (UDESMC_BACKEND=" \
                       f"{os.environ.get('UDESMC_BACKEND', '')!r})"
    compiler = numeric.find_compiler()
    if compiler is None:
        return "skip", "needs the compiled C kernel; no C compiler on this machine ($CC, cc, gcc, clang)"
    robot = load()
    if robot.backend == "c" and compiled.available(robot):
        return None
    return "fail", f"the C compiler {compiler} is present but the compiled {_build_failure()}"


def _build_failure() -> str:
    """What failed to build, with the compiler's message: the kernel and the closed loops loaded again with
    ``UDESMC_BACKEND=c`` (which raises the build's recorded error instead of falling back to numpy)."""
    import os

    from udesmc.errors import ConfigError
    from udesmc.model import load, numeric
    from udesmc.sim import compiled

    saved = os.environ.get("UDESMC_BACKEND")
    os.environ["UDESMC_BACKEND"] = "c"
    numeric.clear_memory()
    try:
        what = "kernel"
        robot = load()
        what = "closed loops"
        compiled.library(robot)
        return f"{what} built on a second try"
    except ConfigError as exc:
        return f"{what} did not build: {exc}"
    finally:
        if saved is None:
            os.environ.pop("UDESMC_BACKEND", None)
        else:
            os.environ["UDESMC_BACKEND"] = saved


def pytest_runtest_setup(item):
    if item.get_closest_marker("requires_c_kernel") is not None:
        state = _c_kernel_state()
        if state is not None:
            kind, why = state
            (pytest.skip if kind == "skip" else pytest.fail)(why)


_BLAS_ENV = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")


@pytest.fixture(scope="session", autouse=True)
def one_blas_thread():
    """One BLAS thread: the suite's matrices are small (at most 18 x 18), extra threads only contend for the cores.

    threadpoolctl limits the BLAS libraries loaded in this process (scipy's own is loaded
    first); the environment does the same for the scripts the tests run in subprocesses.
    """
    import os

    import scipy.linalg  # noqa: F401  (loads scipy's BLAS so that the limit reaches it)

    saved = {k: os.environ.get(k) for k in _BLAS_ENV}
    os.environ.update({k: "1" for k in _BLAS_ENV})
    try:
        with threadpool_limits(limits=1, user_api="blas"):
            yield
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def reference_law(theta, rate, ref_pos, ref_vel, ref_acc, kp, kv, lam, D, eta0):
    """The feedback v (rad/s^2) and surface s (rad/s) written out from the paper, independently of
    :func:`udesmc.control.smc.feedback_law` (the tests' reference for every closed loop).

    Eq. (20)-(23): s = (rate - ref_vel) + lam (theta - ref_pos); Eq. (24)-(25): k = D + eta0 |1 - exp(-|s|)|;
    Eq. (22) with the PD part of Table 4: v = ref_acc - kv (rate - ref_vel) - kp (theta - ref_pos) - k sgn(s),
    sgn(0) = 0.
    """
    theta, rate = np.asarray(theta, dtype=float), np.asarray(rate, dtype=float)
    e_pos, e_rate = theta - np.asarray(ref_pos, dtype=float), rate - np.asarray(ref_vel, dtype=float)
    s = np.asarray(lam, dtype=float) * e_pos + e_rate
    k = np.asarray(D, dtype=float) + np.asarray(eta0, dtype=float) * np.abs(1.0 - np.exp(-np.abs(s)))
    sgn = np.where(s > 0.0, 1.0, np.where(s < 0.0, -1.0, 0.0))
    v = np.asarray(ref_acc, dtype=float) - np.asarray(kv, dtype=float) * e_rate \
        - np.asarray(kp, dtype=float) * e_pos - k * sgn
    return v, s


def reference_rk4(f, x, h):
    """One classical RK4 step of x' = f(x) in numpy: the independent reference the checks integrate (the package's
    one RK4 is udesmc.model.rk4.rk4, in the loop subset)."""
    k1 = f(x)
    k2 = f(x + 0.5 * h * k1)
    k3 = f(x + 0.5 * h * k2)
    k4 = f(x + h * k3)
    return x + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


def transcription_rollout(setup, window: str, result) -> np.ndarray:
    """Per-joint 100 max |e_i| / A_i (%) at the counted nodes of an optimal-control result's own transcription,
    re-derived without a solve: its torque held over each control step, integrated by RK4 at its integration
    step from the window's initial state (what ``optimiser_per_joint_percent`` claims at a feasible solution)."""
    from udesmc.studies import optimal

    sc, robot = setup.scenario, setup.true_robot
    N, K = robot.n_dof, robot.n_joints
    tau = np.asarray(result["tau"], dtype=float)
    t0, t1 = (float(v) for v in result["window_s"])
    hc, h = float(result["control_step_s"]), float(result["integration_step_s"])
    m, sub = int(round(hc / sc.sample_time)), int(round(hc / h))
    assert abs(m * sc.sample_time - hc) < 1e-12 and abs(sub * h - hc) < 1e-12
    U = tau[::m]
    np.testing.assert_array_equal(np.repeat(U, m, axis=0)[:len(tau)], tau)   # held over each control step

    def f(x, u):
        Q = np.zeros(N)
        Q[N - K:] = u + setup.load_torque
        return robot.rhs(x, Q, perturbation=setup.perturbation)

    x = optimal._initial_state(setup, window, t0)
    X = [x]
    for u in U:
        for _ in range(sub):
            x = reference_rk4(lambda y: f(y, u), x, h)
        X.append(x)
    X = np.array(X)
    tn = t0 + np.arange(len(U) + 1) * hc
    counted = tn < t1 - 1e-9 if t1 < sc.duration - 1e-9 else tn <= t1 + 1e-9
    amp = np.asarray(sc.reference.amplitude, dtype=float)
    return 100.0 * np.max(np.abs(X[counted][:, N - K:N] - setup.reference(tn[counted])[0]), axis=0) / amp


def robot_toml(structure, *, base_mass=40.0, link_mass=2.0, link_len=1.0, seed=None) -> str:
    """A robot file with len(structure) arms spread around the base; optional seeded variation of the values."""
    rng = np.random.default_rng(seed)
    jitter = (lambda: 1.0) if seed is None else (lambda: float(rng.uniform(0.7, 1.3)))
    out = [f'name = "test robot {structure}"', "[base]", f"mass = {base_mass * jitter()}", f"inertia = {6.667 * jitter()}"]
    for a, n in enumerate(structure):
        ang = 2 * math.pi * a / len(structure)
        out += ["[[arms]]", f"mount = [{0.5 * math.cos(ang)}, {0.5 * math.sin(ang)}]", f"mount_angle = {ang}"]
        for _ in range(n):
            length = link_len * jitter()
            out += ["[[arms.links]]", f"mass = {link_mass * jitter()}", f"length = {length}",
                    f"com = {0.5 * length * jitter()}", f"inertia = {0.1667 * jitter()}"]
    return "\n".join(out) + "\n"


@pytest.fixture(scope="session")
def robot_files(tmp_path_factory) -> dict:
    """{name: path} of robot files: the user's one arm of two links, three arms of two links, 1x2 seeded variant."""
    d = tmp_path_factory.mktemp("robots")
    files = {}
    for name, structure, seed in (("one_arm_two_links", (2,), None), ("three_arms_two_links", (2, 2, 2), None),
                                  ("varied_one_by_two", (2,), 7)):
        p = Path(d) / f"{name}.toml"
        p.write_text(robot_toml(structure, seed=seed))
        files[name] = p
    return files


@pytest.fixture(scope="session")
def robots(robot_files) -> dict:
    """SpaceRobot objects: the default dual arm and the user files."""
    import udesmc
    out = {"dual_arm": udesmc.model.load()}
    for name, path in robot_files.items():
        out[name] = udesmc.model.load(path)
    return out


@pytest.fixture(scope="session")
def robot():
    """The default dual-arm robot (nominal), its kernel loaded once for the session."""
    from udesmc.model import load
    return load()


@pytest.fixture(scope="session")
def setup(robot):
    """The paper's scenario prepared on the default robot (true plant +20 %, Eq. 40, nominal b)."""
    from udesmc.config import load_scenario
    from udesmc.sim import prepare
    return prepare(load_scenario(), robot)


def analysis_json(script: str, *args: str, timeout: float = 600) -> dict:
    """Run ``analysis/<script>`` in a subprocess (Agg backend) and return the ONE JSON line it must print."""
    import json
    import os
    import subprocess
    import sys
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    r = subprocess.run([sys.executable, str(root / "analysis" / script), *args], capture_output=True, text=True,
                       timeout=timeout, env=dict(os.environ, MPLBACKEND="Agg"), cwd=str(root))
    assert r.returncode == 0, r.stderr
    lines = r.stdout.strip().splitlines()
    assert len(lines) == 1, r.stdout
    return json.loads(lines[0])


def assert_plain_json(doc) -> dict:
    """`doc` (a result's ``to_dict()``) is plain JSON data: it survives ``json.dumps(allow_nan=False)`` and a
    round trip unchanged (dicts with string keys, lists, str, int, float, bool and None only). Returns the doc."""
    import json

    text = json.dumps(doc, allow_nan=False)
    assert json.loads(text) == doc, "to_dict() holds something JSON does not carry as it is (a tuple, an array?)"
    return doc


def synthetic_limit_cycle_study(loop_params):
    """A small :class:`udesmc.studies.limit_cycle.LimitCycleStudy` built from synthetic data (the real study
    runs simulations for minutes): one describing-function analysis of joint 1 of `loop_params` (a
    :class:`udesmc.linear.LoopParameters` with the switching linearised) for both models, no cycle measured."""
    from udesmc.linear.describing import describing_function
    from udesmc.studies.limit_cycle import LimitCycleRow, LimitCycleStudy, MeasuredCycle

    dfa = describing_function(loop_params, 0, 10.0)
    absent = MeasuredCycle(0.0, 0.0, float("nan"), 0.0, False)
    rows = [LimitCycleRow(m, "smc-ude", 1, 1.0, None, 0, absent, float("nan"), float("nan"), True,
                          "saturated fraction", 0.0) for m in ("decoupled", "full")]
    return LimitCycleStudy(rows, {("decoupled", "smc-ude"): [dfa], ("full", "smc-ude"): [dfa]}, (1.0, 2.0), 10.0,
                           0.2, 0.05, {"smc-ude": "saturated"}, {})
