"""Residual vibration of a closed-loop run: the peak link-side error during each rest.

The square task (Fig. 15, Table 5) rests 100 ms after every move. What the arm does in those rests is its
residual vibration: on the compliant plant (``PlantConfig.paper_default``) the lightly damped slow closed-loop
mode (base mode + position/velocity cascade, 10-18 Hz) rings there after each move. The figure used here is
where the tool is, the link side: ``|q_ref - theta_L|`` (``SimLog.q_ref`` minus ``SimLog.q_link``), per axis,
maximized over each rest.

Pure numpy (no extension needed): arrays in, arrays out, SI units (s, rad).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Optional

import numpy as np

__all__ = ["RestVibration", "rest_intervals", "residual_vibration", "residual_vibration_of_log", "DampedModes",
           "damped_modes"]


@dataclass(frozen=True)
class RestVibration:
    """Residual vibration per rest.

    Attributes:
        intervals: (n, 2) start and end time of each rest [s].
        peak_link_error: (n, 2) max over the rest of |q_ref - q_link| per axis [rad].
        peak_time: (n, 2) time of that maximum [s].
    """

    intervals: np.ndarray
    peak_link_error: np.ndarray
    peak_time: np.ndarray

    @property
    def peak_link_error_deg(self) -> np.ndarray:
        """(n, 2) peak link error per rest and axis [deg]."""
        return np.rad2deg(self.peak_link_error)


def rest_intervals(t: np.ndarray, v_ref: np.ndarray, min_duration: float = 0.05,
                   tolerance: float = 0.0) -> np.ndarray:
    """The rests of a logged reference: maximal runs of samples where every axis has |v_ref| <= tolerance,
    lasting at least ``min_duration``.

    Args:
        t: (n,) sample times [s], increasing.
        v_ref: (n, 2) (or (n,)) reference velocity [rad/s].
        min_duration: shortest run that counts as a rest [s], >= 0.
        tolerance: |v_ref| at or below this is "at rest" [rad/s], >= 0.

    Returns:
        (m, 2) array of [start, end] times [s] (end = the last resting sample).
    """
    t = np.asarray(t, dtype=float)
    v = np.asarray(v_ref, dtype=float)
    if v.ndim == 1:
        v = v[:, None]
    if t.ndim != 1 or v.shape[0] != t.shape[0]:
        raise ValueError(f"t ({t.shape}) and v_ref ({v.shape}) must have the same number of samples")
    if not (min_duration >= 0.0):
        raise ValueError(f"min_duration = {min_duration} is invalid: must be >= 0")
    if not (tolerance >= 0.0):
        raise ValueError(f"tolerance = {tolerance} is invalid: must be >= 0")
    still = np.all(np.abs(v) <= tolerance, axis=1)
    out: list[tuple[float, float]] = []
    n = len(t)
    k = 0
    while k < n:
        if not still[k]:
            k += 1
            continue
        j = k
        while j + 1 < n and still[j + 1]:
            j += 1
        if t[j] - t[k] >= min_duration:
            out.append((float(t[k]), float(t[j])))
        k = j + 1
    return np.asarray(out, dtype=float).reshape(-1, 2)


def residual_vibration(t: np.ndarray, q_ref: np.ndarray, q_link: np.ndarray,
                       intervals: np.ndarray) -> RestVibration:
    """Peak link error |q_ref - q_link| per axis within each interval (inclusive bounds).

    Args:
        t: (n,) sample times [s].
        q_ref: (n, 2) link reference [rad].
        q_link: (n, 2) load-side (link) angle [rad].
        intervals: (m, 2) [start, end] times [s], e.g. from :func:`rest_intervals`.

    Returns:
        :class:`RestVibration`; an interval without samples gives NaN.
    """
    t = np.asarray(t, dtype=float)
    qr = np.atleast_2d(np.asarray(q_ref, dtype=float).T).T
    ql = np.atleast_2d(np.asarray(q_link, dtype=float).T).T
    iv = np.asarray(intervals, dtype=float).reshape(-1, 2)
    if qr.shape != ql.shape or qr.shape[0] != t.shape[0]:
        raise ValueError(f"t ({t.shape}), q_ref ({qr.shape}) and q_link ({ql.shape}) must have matching samples")
    err = np.abs(qr - ql)
    m, axes = iv.shape[0], qr.shape[1]
    peak = np.full((m, axes), np.nan)
    when = np.full((m, axes), np.nan)
    for r, (a, b) in enumerate(iv):
        sel = np.flatnonzero((t >= a) & (t <= b))
        if sel.size == 0:
            continue
        k = np.argmax(err[sel], axis=0)
        peak[r] = err[sel[k], np.arange(axes)]
        when[r] = t[sel[k]]
    return RestVibration(iv, peak, when)


def residual_vibration_of_log(log: Any, min_duration: float = 0.05, window: Optional[float] = None,
                              intervals: Optional[np.ndarray] = None) -> RestVibration:
    """:func:`residual_vibration` of a ``dd.SimLog`` (or anything with ``t``, ``q_ref``, ``v_ref``, ``q_link``):
    the rests are found in the logged reference (:func:`rest_intervals`, runs of at least ``min_duration`` [s])
    unless ``intervals`` are given. ``window`` [s], if given, keeps only the first ``window`` seconds of each
    rest: the square task's last rest also holds the settle time ``simulate`` appends (0.2 s by default), so
    ``window = 0.1`` measures every rest over the task's own 100 ms."""
    t = np.asarray(log.t, dtype=float)
    if intervals is None:
        intervals = rest_intervals(t, np.asarray(log.v_ref, dtype=float), min_duration)
    intervals = np.asarray(intervals, dtype=float).reshape(-1, 2).copy()
    if window is not None:
        if not (window > 0.0):
            raise ValueError(f"window = {window} is invalid: must be > 0 [s]")
        intervals[:, 1] = np.minimum(intervals[:, 1], intervals[:, 0] + window)
    return residual_vibration(t, np.asarray(log.q_ref, dtype=float), np.asarray(log.q_link, dtype=float), intervals)


@dataclass(frozen=True)
class DampedModes:
    """Modes fitted to a free response, one per conjugate pair (positive frequency), by frequency.

    Attributes:
        frequency: (m,) natural frequency |s| / 2π [Hz].
        damping_ratio: (m,) ζ = −Re(s) / |s| [-].
        amplitude: (m,) |residue| of the mode in the fitted signal (twice it for the real pair) [signal units].
    """

    frequency: np.ndarray
    damping_ratio: np.ndarray
    amplitude: np.ndarray


def damped_modes(y: np.ndarray, dt: float, order: int, pencil: Optional[int] = None) -> DampedModes:
    """Fits y[k] = Σ r_i z_i^k (a sum of damped exponentials) by the matrix-pencil method (Hua & Sarkar,
    IEEE Trans. ASSP 38(5), 1990: SVD of the Hankel matrix of the samples, rank ``order``, poles from the
    shifted right singular vectors) and returns the oscillatory modes s_i = ln(z_i) / dt.

    A time-domain estimate of modal frequency and damping ratio that uses no model: e.g. of a closed-loop
    response after a step disturbance, to check the eigenvalues of the linearized loop against a simulation.

    Args:
        y: (n,) samples, uniformly spaced.
        dt: sample spacing [s], > 0.
        order: number of exponentials (a real pole counts one, an oscillatory pair two), 1 <= order < n / 3.
        pencil: pencil parameter L, default n // 3 (between order and n - order).

    Returns:
        :class:`DampedModes` of the poles with Im(s) > 0.
    """
    y = np.asarray(y, dtype=float).ravel()
    n = y.size
    if not (dt > 0.0):
        raise ValueError(f"dt = {dt} is invalid: must be > 0 [s]")
    if not (1 <= order < n / 3):
        raise ValueError(f"order = {order} is invalid: must be in [1, n/3) with n = {n} samples")
    L = n // 3 if pencil is None else int(pencil)
    if not (order <= L <= n - order):
        raise ValueError(f"pencil = {L} is invalid: must be in [order, n - order] = [{order}, {n - order}]")
    Y = np.lib.stride_tricks.sliding_window_view(y, L + 1)  # (n - L, L + 1) Hankel matrix
    _, _, vh = np.linalg.svd(Y, full_matrices=False)
    V = vh[:order].T
    z = np.linalg.eigvals(np.linalg.pinv(V[:-1]) @ V[1:]).astype(complex)
    # Residues by least squares on the Vandermonde matrix of the poles.
    Z = z[None, :] ** np.arange(n)[:, None]
    r = np.linalg.lstsq(Z, y.astype(complex), rcond=None)[0]
    s = np.log(z) / dt
    keep = s.imag > 0.0
    s, r = s[keep], r[keep]
    idx = np.argsort(np.abs(s))
    s, r = s[idx], r[idx]
    return DampedModes(np.abs(s) / (2.0 * np.pi), -s.real / np.abs(s), 2.0 * np.abs(r))
