"""``constrained-mocap bench solver``: pose-solver speed against scipy, and soft versus explicit poses.

1. Speed. For each model (shipped human / cyclist / snowboarder, or synthetic chains if the model
   files are missing) and number of point-line correspondences (default 1k, 5k, 20k, four ring
   cameras, 1 px noise), the soft-constrained solve from a perturbed start is timed (per solve and
   per iteration) and compared in the same run with ``scipy.optimize.least_squares`` ('trf' and
   'lm') on the *same* problem: the same residual vector (point-line residuals ``X x n - m`` scaled
   like ours, constraint residuals ``sqrt(w) (P_a - P_b)``, i.e. the same cost) and an analytic
   Jacobian (the tree's point Jacobian; only the 6x6 SE(3) left Jacobian of scipy's root
   parameterisation ``exp(xi) model2world`` is taken by central differences of ``exp_se3``).
   scipy runs with its default tolerances (ftol = xtol = gtol = 1e-8); the final costs of both are
   printed so the reader can check they found the same minimum. Plain least squares (no robust loss,
   no joint limits) for both. A sweep over the DOF (synthetic chains of 10 / 30 / 60 joints at 5k
   correspondences) follows. ``ratio`` = scipy time / our time; ``speedup_vs_scipy`` is the median
   over all problems of the ratio to the *faster* scipy method.
2. Soft versus explicit. For cyclist and snowboarder poses that satisfy the constraints, noisy lines
   (1 px) are solved with soft constraints (the default solver options) and with the constraints as
   equalities (:func:`~constrained_mocap_ros.solver.solve_explicit`); the distance between the two
   poses is the largest over 2000 surface points and all joint centres (mm). The paper reports
   < 5 mm. The same problems are also solved in the paper's own setup (eq. 18/19 rows, data summed
   over correspondences) and with eq. 18/19 rows under the default mean-normalised data, where
   their over-stiff common-mode Hessian stalls them.
3. The planar pedal example: largest |theta_2 - closed form| over its feasible range.

JSON keys: ``speedup_vs_scipy``, ``soft_vs_explicit_mm`` (largest distance seen, default solver),
``soft_vs_explicit_mm_paper_setup``, ``speed`` (one row per problem), ``dof_sweep``,
``soft_vs_explicit`` (one row per pose), ``planar``, ``settings``.
"""
from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import Any

__all__ = ['add_arguments', 'add_parser', 'bench', 'run']


def _ints(text: str) -> list[int]:
    try:
        values = [int(float(v)) for v in text.split(',') if v.strip()]
    except ValueError as err:
        raise argparse.ArgumentTypeError(f'expected comma-separated integers, got {text!r}') from err
    if not values or min(values) < 1:
        raise argparse.ArgumentTypeError(f'expected positive integers, got {text!r}')
    return values


def add_arguments(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """Add this benchmark's options to ``parser``."""
    parser.add_argument('--sizes', type=_ints, default=[1000, 5000, 20000], metavar='N,N,...',
                        help='numbers of correspondences (default 1000,5000,20000)')
    parser.add_argument('--models', default='human,cyclist,snowboarder',
                        help='shipped models to time (default human,cyclist,snowboarder; missing ones '
                        'are replaced by synthetic chains)')
    parser.add_argument('--dof-joints', type=_ints, default=[10, 30, 60], metavar='N,N,...',
                        help='joint counts of the synthetic DOF sweep (default 10,30,60)')
    parser.add_argument('--dof-size', type=int, default=5000, help='correspondences of the DOF sweep (default 5000)')
    parser.add_argument('--poses', type=int, default=3, help='poses per model for soft vs explicit (default 3)')
    parser.add_argument('--pixel-noise', type=float, default=1.0, help='pixel noise sigma (px, default 1)')
    parser.add_argument('--no-scipy', action='store_true', help='skip the scipy comparison')
    parser.add_argument('--repeat', type=int, default=2,
                        help='time every solve (ours and scipy alike) this many times, keep the fastest (default 2)')
    parser.add_argument('--blas-threads', type=int, default=1,
                        help='OpenBLAS threads (default 1: on a shared 2-core machine more threads make '
                        'the small normal equations much slower); 0 leaves the library default')
    parser.add_argument('--seed', type=int, default=0)
    parser.add_argument('--json', metavar='FILE', help='write the result JSON to this file')
    return parser


def add_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """The ``solver`` sub-command of ``constrained-mocap bench``."""
    parser = subparsers.add_parser(
        'solver', help='pose solver: time per iteration/solve vs correspondences and DOF, ratio to scipy, '
        'soft vs explicit distance (mm)',
        description='Pose-solver speed against scipy.optimize.least_squares on the same problems, and the '
        'distance between soft-constrained and explicitly constrained poses (mm).')
    return add_arguments(parser)


# ----------------------------------------------------------------------------------------- helpers
def _consistent_pose(model, rng):
    """A random pose near the initial pose, projected onto the model's constraints (explicit IK)."""
    from constrained_mocap_ros.solver import PointTargets, SolverConfig, solve_explicit
    from constrained_mocap_ros.solver.problems import random_pose, surface_samples

    tree = getattr(model, 'tree', model)
    base = model.initial_pose if getattr(model, 'initial_pose', None) is not None else tree.zero_pose()
    wish = random_pose(tree, rng, around=base, joint_sigma=0.15, rotation_sigma=0.05, translation_sigma=0.03)
    if not getattr(model, 'constraints', ()):
        return wish
    seg, pts = surface_samples(model, rng, 300)
    targets = PointTargets(seg, pts, tree.transform_points(wish, seg, pts))
    return solve_explicit(model, wish, targets=targets, config=SolverConfig(robust_loss='none', max_iterations=5)).pose


def _problem(model, count: int, rng, noise: float):
    """Truth, lines in four ring cameras around the model, and a perturbed start."""
    from constrained_mocap_ros.solver.problems import random_pose, ring_views, surface_samples, synthetic_correspondences

    tree = model.tree if hasattr(model, 'tree') else model
    truth = _consistent_pose(model, rng)
    seg, pts = surface_samples(model, rng, count)
    centre = tree.transform_points(truth, seg, pts).mean(axis=0)
    views = ring_views(4, target=centre, radius=4.0, height=centre[2] + 0.5)
    corr, _ = synthetic_correspondences(tree, truth, seg, pts, views, rng, pixel_noise=noise)
    start = random_pose(tree, rng, around=truth, joint_sigma=0.05, rotation_sigma=0.03, translation_sigma=0.03)
    return truth, corr, start


def _left_jacobian(xi):
    """6x6 left Jacobian of exp_se3 at xi: exp(xi + d) ~ exp(J d) exp(xi) (central differences)."""
    import numpy as np

    from constrained_mocap_ros.kinematics import exp_se3, log_se3

    h = 1e-6
    out = np.empty((6, 6))
    for k in range(6):
        e = np.zeros(6)
        e[k] = h
        out[:, k] = log_se3(exp_se3(xi + e) @ np.linalg.inv(exp_se3(xi - e))) / (2 * h)
    return out


def _scipy_solve(solver, problem, start, method: str):
    """scipy.optimize.least_squares on exactly our cost; returns (result, seconds)."""
    import numpy as np
    from scipy.optimize import least_squares

    from constrained_mocap_ros.kinematics import Pose, exp_se3
    from constrained_mocap_ros.solver.rows import _cross_columns, constraint_jacobian

    tree = solver.tree
    corr, cons = problem.corr, problem.cons
    sw_data = np.sqrt(problem.data_scale * corr.weights)[:, None]
    sw_cons = np.sqrt(cons.weights)[:, None] if len(cons) else np.zeros((0, 1))
    m0 = start.model2world

    def pose_of(x):
        return Pose(exp_se3(x[:6]) @ m0, x[6:])

    def fun(x):
        pose = pose_of(x)
        world = tree.transform_points(pose, corr.segments, corr.points)
        parts = [(sw_data * (np.cross(world, corr.lines_n) - corr.lines_m)).ravel()]
        if len(cons):
            c, _ = constraint_jacobian(tree, pose, cons)
            parts.append((sw_cons * c).ravel())
        return np.concatenate(parts)

    def jac(x):
        pose = pose_of(x)
        world = tree.transform_points(pose, corr.segments, corr.points)
        j = tree.point_jacobian(pose, corr.segments, world)
        blocks = [(-_cross_columns(corr.lines_n, j) * sw_data[:, :, None]).reshape(-1, tree.n_dof)]
        if len(cons):
            _, cj = constraint_jacobian(tree, pose, cons)
            blocks.append((cj * sw_cons[:, :, None]).reshape(-1, tree.n_dof))
        out = np.concatenate(blocks)
        out[:, :6] = out[:, :6] @ _left_jacobian(x[:6])
        return out

    x0 = np.concatenate([np.zeros(6), start.theta])
    t0 = time.perf_counter()
    res = least_squares(fun, x0, jac=jac, method=method)
    return res, time.perf_counter() - t0


def _speed_row(label: str, model, count: int, rng, noise: float, with_scipy: bool, repeat: int) -> dict[str, Any]:
    from constrained_mocap_ros.solver import PoseSolver, SolverConfig

    truth, corr, start = _problem(model, count, rng, noise)
    cfg = SolverConfig(robust_loss='none', joint_limits='none', max_iterations=100)
    solver = PoseSolver(model, config=cfg)
    t_ours = float('inf')
    for _ in range(max(repeat, 1)):
        t0 = time.perf_counter()
        ours = solver.solve(start, corr)
        t_ours = min(t_ours, time.perf_counter() - t0)
    tree = solver.tree
    row: dict[str, Any] = {
        'model': label, 'dof': tree.n_dof, 'correspondences': len(corr),
        'constraint_pairs': len(solver.problem().cons),
        'ours_s': t_ours, 'ours_iterations': ours.iterations, 'ours_ms_per_iteration': 1e3 * t_ours / max(ours.iterations, 1),
        'ours_converged': ours.converged, 'ours_cost': ours.cost,
    }
    if with_scipy:
        problem = solver.problem(corr)
        for method in ('trf', 'lm'):
            t = float('inf')
            for _ in range(max(repeat, 1)):
                res, dt = _scipy_solve(solver, problem, start, method)
                t = min(t, dt)
            row[f'scipy_{method}_s'] = t
            row[f'scipy_{method}_nfev'] = int(res.nfev)
            row[f'scipy_{method}_njev'] = int(res.njev) if res.njev is not None else None
            row[f'scipy_{method}_cost'] = float(2.0 * res.cost)  # scipy's cost is half the sum of squares
            row[f'ratio_{method}'] = t / t_ours
        row['ratio_best_scipy'] = min(row['ratio_trf'], row['ratio_lm'])
        best = min(row['scipy_trf_cost'], row['scipy_lm_cost'])
        row['cost_relative_difference'] = abs(row['ours_cost'] - best) / best if best > 0 else 0.0
    return row


#: Soft-constrained variants compared with the explicit solve: name -> SolverConfig overrides.
SOFT_VARIANTS = {
    'default': {},  # 'relative' rows, data weights normalised to a mean
    'paper': {'constraint_rows': 'paper', 'data_normalization': 'sum'},  # eq. 18/19 rows, summed data
    'paper_rows_mean': {'constraint_rows': 'paper'},  # eq. 18/19 rows with the default normalisation
}


def _soft_vs_explicit(model, label: str, rng, poses: int, noise: float) -> list[dict[str, Any]]:
    import numpy as np

    from constrained_mocap_ros.solver import PoseSolver, SolverConfig, solve_explicit
    from constrained_mocap_ros.solver.problems import surface_samples

    tree = model.tree
    rows = []
    seg, pts = surface_samples(model, rng, 2000)

    def gap(a, b):
        surf = np.linalg.norm(tree.transform_points(a, seg, pts) - tree.transform_points(b, seg, pts), axis=1)
        joints = np.linalg.norm(tree.segment_frames(a)[:, :3, 3] - tree.segment_frames(b)[:, :3, 3], axis=1)
        return 1e3 * float(max(surf.max(), joints.max()))

    for k in range(poses):
        truth, corr, start = _problem(model, 3000, rng, noise)
        t0 = time.perf_counter()
        hard = solve_explicit(model, start, corr, config=SolverConfig(max_iterations=100))
        row: dict[str, Any] = {
            'model': label, 'pose': k, 'explicit_s': time.perf_counter() - t0,
            'explicit_iterations': hard.iterations, 'explicit_converged': hard.converged,
            'explicit_status': hard.status, 'explicit_vs_truth_mm': gap(hard.pose, truth),
            'explicit_constraint_max_mm': hard.max_constraint_distance_mm,
        }
        for variant, overrides in SOFT_VARIANTS.items():
            t0 = time.perf_counter()
            soft = PoseSolver(model, config=SolverConfig(max_iterations=100, **overrides)).solve(start, corr)
            key = 'soft' if variant == 'default' else variant
            row.update({
                f'{key}_vs_explicit_mm': gap(soft.pose, hard.pose), f'{key}_vs_truth_mm': gap(soft.pose, truth),
                f'{key}_constraint_max_mm': soft.max_constraint_distance_mm,
                f'{key}_iterations': soft.iterations, f'{key}_converged': soft.converged,
                f'{key}_s': time.perf_counter() - t0,
            })
        rows.append(row)
    return rows


def _planar() -> dict[str, Any]:
    import numpy as np

    from constrained_mocap_ros.solver.planar import feasible_theta1_range, solve_pedal, theta2_closed_form

    lo, hi = feasible_theta1_range()
    worst, circle, iters = 0.0, 0.0, []
    for branch in (1, -1):
        for t1 in np.linspace(lo, hi, 23)[1:-1]:
            expected = float(theta2_closed_form(t1, branch))
            sol = solve_pedal(t1, expected + 0.05)
            worst = max(worst, abs(sol.theta2 - expected))
            circle = max(circle, sol.circle_distance)
            iters.append(sol.iterations)
    return {'theta1_range_rad': [lo, hi], 'max_theta2_error_rad': worst, 'max_circle_distance': circle,
            'median_iterations': float(np.median(iters))}


def _print(text: str) -> None:
    print(text, flush=True)


# -------------------------------------------------------------------------------------------- run
def bench(args: argparse.Namespace) -> dict[str, Any]:
    """Run the benchmark, printing tables as it goes; returns the result dict."""
    import numpy as np

    from constrained_mocap_ros.solver.problems import synthetic_tree

    blas = 'library default'
    if args.blas_threads > 0:
        try:
            from constrained_mocap_ros.region.blas import set_blas_threads
        except ImportError:
            set_blas_threads = None
        if set_blas_threads is not None and set_blas_threads(args.blas_threads):
            blas = str(args.blas_threads)
    rng = np.random.default_rng(args.seed)
    models = {}
    try:
        from constrained_mocap_ros.model import load_model, shipped_models

        available = set(shipped_models())
    except ImportError:
        available, load_model = set(), None
    for name in [n.strip() for n in args.models.split(',') if n.strip()]:
        if name in available:
            models[name] = load_model(name)
    if not models:
        for joints in (12, 30):
            models[f'synthetic{joints}'] = synthetic_tree(joints, rng)
    t_start = time.perf_counter()

    _print(f'solver benchmark: 4 ring cameras, {args.pixel_noise:g} px noise, BLAS threads: {blas}, '
           f'fastest of {args.repeat} runs')
    head = (f'{"model":<14}{"dof":>4}{"corr":>7}{"pairs":>6}{"iters":>6}{"ours s":>9}{"ms/it":>8}'
            + ('' if args.no_scipy else f'{"trf s":>8}{"ratio":>7}{"lm s":>8}{"ratio":>7}{"cost ours":>11}{"cost scipy":>11}'))
    _print(head)

    def show(row):
        line = (f'{row["model"]:<14}{row["dof"]:>4}{row["correspondences"]:>7}{row["constraint_pairs"]:>6}'
                f'{row["ours_iterations"]:>6}{row["ours_s"]:>9.3f}{row["ours_ms_per_iteration"]:>8.1f}')
        if 'ratio_trf' in row:
            line += (f'{row["scipy_trf_s"]:>8.2f}{row["ratio_trf"]:>7.1f}{row["scipy_lm_s"]:>8.2f}{row["ratio_lm"]:>7.1f}'
                     f'{row["ours_cost"]:>11.3e}{min(row["scipy_trf_cost"], row["scipy_lm_cost"]):>11.3e}')
        _print(line)

    speed = []
    for name, model in models.items():
        for count in args.sizes:
            row = _speed_row(name, model, count, rng, args.pixel_noise, not args.no_scipy, args.repeat)
            speed.append(row)
            show(row)
    _print('DOF sweep (synthetic chains, no constraints):')
    sweep = []
    for joints in args.dof_joints:
        tree = synthetic_tree(joints, rng)
        row = _speed_row(f'chain{joints}', tree, args.dof_size, rng, args.pixel_noise, not args.no_scipy, args.repeat)
        sweep.append(row)
        show(row)

    pairs = []
    for name in ('cyclist', 'snowboarder'):
        if name in available:
            pairs.extend(_soft_vs_explicit(models.get(name) or load_model(name), name, rng, args.poses, args.pixel_noise))
    if pairs:
        _print('soft vs explicit (3000 lines, 1 px noise; pose distance = max over 2000 surface points and all joint '
               'centres, mm; c = largest constraint pair distance, mm; it = iterations, * = hit the 100 cap):')
        _print(f'{"":<17}{"---- default ----":>24}{"-- paper setup --":>24}{"paper rows, mean":>24}{"-- explicit --":>18}')
        _print(f'{"model":<12}{"pose":>5}' + f'{"dist":>9}{"c":>9}{"it":>6}' * 3 + f'{"c":>10}{"it":>4}{"truth":>8}')

        def cell(r, key):
            star = '' if r[f'{key}_converged'] else '*'
            return f'{r[f"{key}_vs_explicit_mm"]:>9.3f}{r[f"{key}_constraint_max_mm"]:>9.3f}{r[f"{key}_iterations"]:>5}{star:1}'

        for r in pairs:
            _print(f'{r["model"]:<12}{r["pose"]:>5}' + cell(r, 'soft') + cell(r, 'paper') + cell(r, 'paper_rows_mean')
                   + f'{r["explicit_constraint_max_mm"]:>10.1e}{r["explicit_iterations"]:>4}{r["explicit_vs_truth_mm"]:>8.2f}')
        _print('  default: exact (J_a - J_b) constraint rows, data weights normalised to a mean (set weights as in the '
               'model file); paper setup: eq. 18/19 rows, data summed over correspondences')
    planar = _planar()
    _print(f'planar pedal: theta_1 in [{planar["theta1_range_rad"][0]:.4f}, {planar["theta1_range_rad"][1]:.4f}] rad, '
           f'max |theta_2 - closed form| = {planar["max_theta2_error_rad"]:.1e} rad, '
           f'max circle distance {planar["max_circle_distance"]:.1e}')

    ratios = [r['ratio_best_scipy'] for r in speed + sweep if 'ratio_best_scipy' in r]
    result = {
        'benchmark': 'solver',
        'speedup_vs_scipy': float(np.median(ratios)) if ratios else None,
        'soft_vs_explicit_mm': max((r['soft_vs_explicit_mm'] for r in pairs), default=None),
        'soft_vs_explicit_mm_paper_setup': max((r['paper_vs_explicit_mm'] for r in pairs), default=None),
        'speed': speed,
        'dof_sweep': sweep,
        'soft_vs_explicit': pairs,
        'planar': planar,
        'settings': {
            'sizes': args.sizes, 'models': list(models), 'pixel_noise_px': args.pixel_noise,
            'cameras': 4, 'blas_threads': blas, 'seed': args.seed, 'repeat': args.repeat,
            'scipy': 'least_squares, default tolerances, analytic Jacobian (SE(3) left Jacobian of the root '
                     'parameterisation by central differences), same residuals and cost as ours',
        },
        'seconds': time.perf_counter() - t_start,
    }
    if ratios:
        _print(f'speedup_vs_scipy (median of scipy time / ours, faster scipy method): {result["speedup_vs_scipy"]:.1f}')
    if pairs:
        _print(f'soft_vs_explicit_mm (largest, default solver): {result["soft_vs_explicit_mm"]:.3f}; '
               f'paper setup: {result["soft_vs_explicit_mm_paper_setup"]:.3f}')
    _print(f'total {result["seconds"]:.1f} s')
    return result


def run(args: argparse.Namespace) -> int:
    """Run, print the tables, write ``--json``."""
    result = bench(args)
    if args.json:
        Path(args.json).write_text(json.dumps(result, indent=2, default=float) + '\n', encoding='utf-8')
        print(f'wrote {args.json}')
    return 0
