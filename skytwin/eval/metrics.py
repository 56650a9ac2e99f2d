"""Trajectory metrics, pure numpy (no I/O): association, SE(3) alignment, ATE, RPE, NEES, windows.

Conventions follow evo (and are tested against it to 1 mm): ATE is the RMSE of the translation error
norm ‖p_est − p_ref‖ over time-associated poses (nearest timestamp within `max_diff`, as
`evo.core.sync.associate_trajectories`); the aligned ATE first applies the least-squares SE(3)
(Umeyama, no scale) taking the estimate onto the reference. RPE is evo's `RPE` translation part with
`delta` in metres (consecutive, not all pairs), computed by evo's own core. Positions are world ENU
[m]; times [s].
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from skytwin.core.errors import EvalError


@dataclass(frozen=True)
class Association:
    """Indices pairing estimate samples with reference samples."""

    i_est: np.ndarray
    i_ref: np.ndarray


def associate(t_est: np.ndarray, t_ref: np.ndarray, max_diff: float = 0.01) -> Association:
    """Nearest reference time for every estimate time within `max_diff` [s]; t_ref sorted ascending.

    Same tie rule as evo: the later neighbour wins only if it is strictly nearer.
    """
    t_est, t_ref = np.asarray(t_est, float), np.asarray(t_ref, float)
    if len(t_ref) == 0 or len(t_est) == 0:
        raise EvalError("associate: an empty trajectory")
    if not (np.diff(t_ref) >= 0).all():
        raise EvalError("associate: reference timestamps are not sorted")
    upper = np.clip(np.searchsorted(t_ref, t_est, side="right"), 0, len(t_ref) - 1)
    lower = np.clip(upper - 1, 0, len(t_ref) - 1)
    d_up = t_ref[upper] - t_est
    d_lo = np.where(upper > 0, t_est - t_ref[lower], np.inf)
    use_up = (d_up <= max_diff) & (d_up < d_lo)
    use_lo = ~use_up & (d_lo <= max_diff)
    inside = (t_est >= t_ref[0] - max_diff) & (t_est <= t_ref[-1] + max_diff)
    ok = (use_up | use_lo) & inside
    i_ref = np.where(use_up, upper, lower)[ok]
    i_est = np.flatnonzero(ok)
    if len(i_est) == 0:
        raise EvalError(f"associate: no estimate time lies within {max_diff} s of a reference time")
    return Association(i_est, i_ref)


def umeyama_se3(src: np.ndarray, dst: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Least-squares rotation R and translation t with dst ≈ R·src + t (Umeyama 1991, no scale)."""
    src, dst = np.asarray(src, float), np.asarray(dst, float)
    if len(src) < 3:
        raise EvalError(f"SE(3) alignment needs at least 3 poses, got {len(src)}")
    mu_s, mu_d = src.mean(axis=0), dst.mean(axis=0)
    cov = (dst - mu_d).T @ (src - mu_s) / len(src)
    U, _d, Vt = np.linalg.svd(cov)
    S = np.eye(3)
    if np.linalg.det(U) * np.linalg.det(Vt) < 0:
        S[2, 2] = -1.0
    R = U @ S @ Vt
    return R, mu_d - R @ mu_s


def anchor_at_first_pose(p_est0: np.ndarray, q_est0_wxyz: np.ndarray, p_ref0: np.ndarray,
                         q_ref0_wxyz: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(R, t) of the yaw + translation that puts an estimate's first pose on the truth's: the gauge of a
    VIO, whose position and yaw are unobservable and fixed at its start (gravity fixes roll and pitch)."""
    from scipy.spatial.transform import Rotation

    delta = (Rotation.from_quat(np.roll(q_ref0_wxyz, -1)) * Rotation.from_quat(np.roll(q_est0_wxyz, -1)).inv())
    m = delta.as_matrix()
    yaw = np.arctan2(m[1, 0], m[0, 0])
    R = np.array([[np.cos(yaw), -np.sin(yaw), 0.0], [np.sin(yaw), np.cos(yaw), 0.0], [0.0, 0.0, 1.0]])
    return R, np.asarray(p_ref0, float) - R @ np.asarray(p_est0, float)


def translation_errors(p_est: np.ndarray, p_ref: np.ndarray) -> np.ndarray:
    """Per-pose error vectors p_est − p_ref (N×3) [m]."""
    return np.asarray(p_est, float) - np.asarray(p_ref, float)


def rmse(values: np.ndarray) -> float:
    """Root mean square of error norms (N) or error vectors (N×3)."""
    v = np.asarray(values, float)
    if v.ndim == 2:
        v = np.linalg.norm(v, axis=1)
    return float(np.sqrt(np.mean(v ** 2))) if len(v) else float("nan")


def nees(errors: np.ndarray, covariances: np.ndarray) -> np.ndarray:
    """Per-pose normalised estimation error squared e^T Σ^{-1} e; NaN where Σ is unknown or singular."""
    errors, covariances = np.asarray(errors, float), np.asarray(covariances, float)
    out = np.full(len(errors), np.nan)
    for k, (e, c) in enumerate(zip(errors, covariances, strict=True)):
        if not np.isfinite(c).all():
            continue
        try:
            out[k] = float(e @ np.linalg.solve(c, e))
        except np.linalg.LinAlgError:
            continue
    return out


def window_mask(t: np.ndarray, windows: list[tuple[float, float]]) -> np.ndarray:
    """True where t lies in any [start, end) window."""
    t = np.asarray(t, float)
    mask = np.zeros(len(t), dtype=bool)
    for start, end in windows:
        mask |= (t >= start) & (t < end)
    return mask


def rpe_translation_rmse(t: np.ndarray, p_ref: np.ndarray, q_ref_wxyz: np.ndarray, p_est: np.ndarray,
                         q_est_wxyz: np.ndarray, delta_m: float) -> float | None:
    """evo's RPE (translation part, RMSE) over `delta_m` metres of the reference's path, on associated
    poses; None if the path is shorter than `delta_m`."""
    from evo.core import metrics as evo_metrics
    from evo.core.trajectory import PoseTrajectory3D

    ref = PoseTrajectory3D(np.asarray(p_ref, float), np.asarray(q_ref_wxyz, float), np.asarray(t, float))
    est = PoseTrajectory3D(np.asarray(p_est, float), np.asarray(q_est_wxyz, float), np.asarray(t, float))
    if ref.path_length < delta_m or len(t) < 2:
        return None
    rpe = evo_metrics.RPE(evo_metrics.PoseRelation.translation_part, delta=delta_m,
                          delta_unit=evo_metrics.Unit.meters, all_pairs=False)
    try:
        rpe.process_data((ref, est))
    except evo_metrics.MetricsException:
        return None
    return float(rpe.get_statistic(evo_metrics.StatisticsType.rmse))
