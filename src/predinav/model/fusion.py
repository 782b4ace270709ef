"""Self-motion fused with vision: the extended Kalman filter of ``FusionParams``.

The paper's model predicts each pose from its own last movement and names inertial input as
future work. Given a measured self-motion, :class:`SelfMotionFilter` makes it the prediction
(path integration) and weighs the grid match of Eq. 2 against it by the two uncertainties
(Thrun, Burgard and Fox, *Probabilistic Robotics*, 2005, ch. 3 and 7). Its state is the pose
(x, y, heading) in the active place cell's frame and two states of the sensor: the gyro's bias
(rad per step) and the odometer's scale error. The Navigator owns the pose itself; the filter
keeps the covariance and the sensor's calibration, and computes the prediction and the update.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from predinav.errors import ContextError
from predinav.model.params import FusionParams
from predinav.self_motion import SelfMotion


@dataclass(frozen=True, eq=False)
class FilterState:
    """What the self-motion filter carries from one step to the next (``FusionParams``): kept
    with a saved map, so that a fused run resumed from it goes on as if never interrupted."""

    covariance: np.ndarray | None
    """Covariance (5, 5) of (x, y, heading, gyro bias, scale error), the pose in the active
    place cell's frame; None when the last step was given no self-motion."""
    sensor: tuple[float, float]
    """The estimated gyro bias (rad per step) and odometer scale error."""
    sensor_covariance: np.ndarray
    """Their covariance (2, 2)."""
    noise: tuple[float, ...] = ()
    """The sums of the measured sensor noise (``FusionParams.noise_evidence``; empty: none
    measured)."""
    chain: tuple[float, ...] = ()
    """The last fused match's residual and declared variances, and its difference when it had
    one (6 or 9 numbers; empty: the next match starts a new chain)."""

    def __post_init__(self) -> None:
        def square(name: str, value: object, n: int) -> None:
            a = np.asarray(value, dtype=float)
            if a.shape != (n, n) or not np.all(np.isfinite(a)) or not np.allclose(a, a.T):
                raise ContextError(
                    f"FilterState.{name} must be a finite symmetric {n} x {n} matrix"
                )

        if self.covariance is not None:
            square("covariance", self.covariance, 5)
        square("sensor_covariance", self.sensor_covariance, 2)
        if len(self.sensor) != 2 or not all(np.isfinite(v) for v in self.sensor):
            raise ContextError("FilterState.sensor must be two finite numbers")
        for name, sizes in (("noise", (0, _N_SUMS)), ("chain", (0, 6, 9))):
            v = getattr(self, name)
            if len(v) not in sizes or not all(math.isfinite(x) for x in v):
                raise ContextError(
                    f"FilterState.{name} must be {' or '.join(map(str, sizes))} finite numbers"
                )

    @property
    def calibrated(self) -> bool:
        """Whether anything here differs from a fresh Navigator's (fusion has run)."""
        return (
            self.covariance is not None
            or any(v != 0.0 for v in self.sensor)
            or any(v != 0.0 for v in self.noise)
            or bool(self.chain)
        )


class SelfMotionFilter:
    """The covariance and the sensor's calibration of the fused pose, and the EKF's steps.

    ``spacing`` (the primary grid module's, BU) and ``n_heading_cells`` scale the grid match's
    deviations (``FusionParams.sigma_xy`` is in grid spacings, ``sigma_heading_cells`` in head
    direction cells).
    """

    def __init__(self, params: FusionParams, spacing: float, n_heading_cells: int) -> None:
        self.params = params
        self._spacing = float(spacing)
        self._n_heading_cells = int(n_heading_cells)
        self.cov: np.ndarray | None = None
        """Covariance (5, 5) of the pose and the sensor (None: not kept, or unknown)."""
        self.sensor = np.zeros(2)
        """The sensor's estimated gyro bias (rad per step) and scale error."""
        self.sensor_cov = np.diag(
            [math.radians(params.bias_prior_deg) ** 2, params.scale_prior**2]
        )
        self.noise = np.zeros(_N_SUMS)
        """Sums of the measured noise: per group (position, heading) the lag-one products of
        the differences, the declared view variances they pair with, the squared differences,
        the declared view variances and motion variances they pair with; then the count."""
        self._chain: np.ndarray | None = None  # (3, 3): residual, declared view variances, d
        self._open: np.ndarray | None = None  # the chain while a predicted step awaits its view
        self._motion_var = np.zeros(2)  # the declared motion variances of the predicted step
        self._scales: tuple[float, np.ndarray, np.ndarray] | None = None

    # the state -----------------------------------------------------------------------------------
    @property
    def state(self) -> FilterState:
        """A copy of the state, for saving with a map."""
        chain: tuple[float, ...] = ()
        if self._chain is not None:
            rows = self._chain if np.all(np.isfinite(self._chain[2])) else self._chain[:2]
            chain = tuple(float(v) for v in rows.ravel())
        return FilterState(
            None if self.cov is None else self.cov.copy(),
            (float(self.sensor[0]), float(self.sensor[1])),
            self.sensor_cov.copy(),
            tuple(float(v) for v in self.noise) if np.any(self.noise) else (),
            chain,
        )

    def set_state(self, state: FilterState) -> None:
        if not isinstance(state, FilterState):
            raise ContextError(f"the filter's state must be a FilterState, got {state!r}")
        self.cov = None if state.covariance is None else np.array(state.covariance, float)
        self.sensor = np.array(state.sensor, dtype=float)
        self.sensor_cov = np.array(state.sensor_covariance, dtype=float)
        self.noise = np.array(state.noise, float) if state.noise else np.zeros(_N_SUMS)
        self._scales = None
        self._open = None
        self._chain = None
        if state.chain:
            chain = np.full((3, 3), np.nan)
            chain.ravel()[: len(state.chain)] = state.chain
            self._chain = chain

    def forget(self) -> None:
        """The pose's uncertainty is unknown from here (a step without self-motion)."""
        self.cov = None
        self._chain = None

    def noise_scales(self) -> tuple[np.ndarray, np.ndarray]:
        """The measured over the declared variance (``FusionParams.noise_evidence``) of the view
        and of the motion, each (3,) for (x, y, heading): 1 where the measurement is too short
        or too uncertain to say otherwise."""
        n = self.noise
        if self._scales is None or self._scales[0] != n[-1]:
            self._scales = (n[-1], *noise_scales(n, self.params))
        return self._scales[1].copy(), self._scales[2].copy()

    def reset(self, pose: np.ndarray | float) -> None:
        """The pose has just been set: ``pose`` is its covariance (3, 3), or the quality of the
        match that set it; the sensor's part is kept."""
        self.cov = self.fresh(pose)
        self._chain = None

    def fresh(self, pose: np.ndarray | float) -> np.ndarray:
        """The covariance of a pose just set (see ``reset``), the sensor's part kept."""
        cov = np.zeros((5, 5))
        cov[:3, :3] = self.match_covariance(pose) if np.ndim(pose) == 0 else pose
        cov[3:, 3:] = self.sensor_cov
        return cov

    def frame_defined(self) -> None:
        """A new place cell's frame was just defined by the pose: the pose is exact in it and
        correlated with nothing (the sensor's calibration is kept)."""
        self._chain = None
        if self.cov is not None:
            self.cov[:3, :] = 0.0
            self.cov[:, :3] = 0.0

    def rotate(self, r: np.ndarray) -> None:
        """The pose's frame turned by the rotation matrix ``r`` (2, 2): so does its covariance."""
        self._chain = None  # differences are taken within one frame
        if self.cov is not None:
            t = np.eye(5)
            t[:2, :2] = r
            self.cov = t @ self.cov @ t.T

    # the EKF -------------------------------------------------------------------------------------
    def match_covariance(self, quality: float) -> np.ndarray:
        """The grid match's covariance: ``sigma_xy`` spacings and ``sigma_heading_cells`` head
        direction cells over the quality q (floored at ``min_quality``), independent axes."""
        fp = self.params
        q = max(float(quality), fp.min_quality)
        sxy = fp.sigma_xy * self._spacing / q
        sh = math.radians(fp.sigma_heading_cells * 360.0 / self._n_heading_cells) / q
        return np.diag(self.noise_scales()[0] * np.array([sxy * sxy, sxy * sxy, sh * sh]))

    def predict(
        self,
        position: np.ndarray,
        heading: float,
        velocity: np.ndarray,
        motion: SelfMotion,
        last_quality: float,
    ) -> tuple[np.ndarray, float]:
        """Path integration: the measured movement, corrected by the sensor's estimated bias and
        scale, applied to the pose; the covariance propagated through the motion's Jacobians. A
        gyro alone measures the turn; the translation is then ``velocity`` (the model's last
        movement) turned by it (``sigma_velocity``). ``last_quality`` sets the pose's
        uncertainty when none is kept."""
        fp = self.params
        cov = self.cov if self.cov is not None else self.fresh(last_quality)
        bias, scale = float(self.sensor[0]), float(self.sensor[1])
        h = heading
        c, s = math.cos(h), math.sin(h)
        pred_head = h + motion.turn - bias
        jac = np.eye(5)
        jac[2, 3] = -1.0
        noise = np.zeros((5, 5))
        if motion.translation_measured:
            f, lat = float(motion.forward), float(motion.lateral)
            k = 1.0 / (1.0 + scale)
            fc, lc = f * k, lat * k
            pred_pos = position + np.array([c * fc - s * lc, s * fc + c * lc])
            jac[0, 2], jac[1, 2] = -s * fc - c * lc, c * fc - s * lc
            dk = -k * k  # d(1 / (1 + scale)) / d scale
            jac[0, 4], jac[1, 4] = dk * (c * f - s * lat), dk * (s * f + c * lat)
            rot = np.array([[c, -s], [s, c]]) * k
            measured = np.diag([motion.sigma_forward**2, motion.sigma_lateral**2])
            noise[:2, :2] = rot @ measured @ rot.T
        else:
            # the last movement, turned with the agent (a constant velocity in the body frame)
            turned = motion.turn - bias
            ct, st = math.cos(turned), math.sin(turned)
            v = velocity
            step = np.array([ct * v[0] - st * v[1], st * v[0] + ct * v[1]])
            pred_pos = position + step
            jac[0, 3], jac[1, 3] = step[1], -step[0]  # d step / d bias
            noise[0, 0] = noise[1, 1] = fp.sigma_velocity**2
        noise[2, 2] = motion.sigma_turn**2
        self._motion_var = np.array([noise[0, 0] + noise[1, 1], noise[2, 2]])
        scale = self.noise_scales()[1]
        noise[:2, :2] *= scale[0]
        noise[2, 2] *= scale[2]
        # a step whose view is not fused ends the chain of differences
        self._open, self._chain = self._chain, None
        noise[3, 3] = math.radians(fp.bias_walk_deg) ** 2
        noise[4, 4] = fp.scale_walk**2
        self.cov = jac @ cov @ jac.T + noise
        self.sensor_cov = self.cov[3:, 3:].copy()
        return pred_pos, pred_head

    def gate(self, innovation: np.ndarray, view_cov: np.ndarray) -> bool:
        """Whether a match may be fused: its innovation's Mahalanobis distance is within the
        chi-square gate of ``gate_probability``. A refused view leaves the model dead-reckoning,
        whose uncertainty grows until a view that fits is taken again."""
        fp = self.params
        if fp.gate_probability is None or self.cov is None:
            return True
        r = innovation
        s = self.cov[:3, :3] + view_cov
        return float(r @ np.linalg.solve(s, r)) <= _chi2_3(fp.gate_probability)

    def update(self, innovation: np.ndarray, view_cov: np.ndarray) -> np.ndarray:
        """The EKF update: the correction (3,) of the predicted pose by the Kalman gain; through
        their correlations the sensor's bias and scale are corrected too (Joseph form: the
        covariance stays symmetric and positive)."""
        cov = self.cov if self.cov is not None else self.fresh(view_cov)
        gain = cov[:, :3] @ np.linalg.inv(cov[:3, :3] + view_cov)  # (5, 3)
        update = gain @ innovation
        self._measure_noise(innovation, update[:3], np.diag(view_cov) / self.noise_scales()[0])
        self.sensor = self.sensor + update[3:]
        keep = np.eye(5)
        keep[:, :3] -= gain
        self.cov = keep @ cov @ keep.T + gain @ view_cov @ gain.T
        self.sensor_cov = self.cov[3:, 3:].copy()
        return update[:3]

    def _measure_noise(
        self, innovation: np.ndarray, correction: np.ndarray, view_var: np.ndarray
    ) -> None:
        """One fused match in the chain of differences (``FusionParams.noise_evidence``): the
        innovation less the last match's residual is the difference d of the two matches less
        the measured movement, whatever the filter's weights."""
        last, self._open = self._open, None
        d = np.full(3, np.nan)
        if last is not None:
            d = innovation - last[0]
            d[2] = math.remainder(d[2], 2.0 * math.pi)
            if np.all(np.isfinite(last[2])):
                n, d_prev, v_prev = self.noise, last[2], last[1]
                for g, (dim, cur, prev) in enumerate(
                    (
                        (slice(0, 2), view_var[0] + view_var[1], v_prev[0] + v_prev[1]),
                        (slice(2, 3), view_var[2], v_prev[2]),
                    )
                ):
                    n[5 * g] += float(d[dim] @ d_prev[dim])
                    n[5 * g + 1] += prev
                    n[5 * g + 2] += float(d[dim] @ d[dim])
                    n[5 * g + 3] += cur + prev
                    n[5 * g + 4] += self._motion_var[g]
                n[-1] += 1.0
        self._chain = np.stack([innovation - correction, view_var, d])


_N_SUMS = 11
"""Five sums per group (position, heading) and the count (``SelfMotionFilter.noise``)."""


def noise_scales(n: np.ndarray, fp: FusionParams) -> tuple[np.ndarray, np.ndarray]:
    """The view's and the motion's variance scales (3,) from the sums ``n``: per group the
    method of moments on the differences' lag-one covariance (-var v) and variance (2 var v +
    var w), each ratio used when it lies ``noise_evidence`` standard errors from 1 (errors of
    Gaussian, serially independent v and w; the view's only upwards)."""
    view, motion = np.ones(3), np.ones(3)
    k = float(n[-1])
    z = fp.noise_evidence
    if z is None or k < fp.noise_min_steps:
        return view, motion
    for g, dims in enumerate((slice(0, 2), slice(2, 3))):
        cross, v_prev, sq, v_sum, m_sum = n[5 * g : 5 * g + 5]
        if v_prev <= 0.0 or m_sum <= 0.0:
            continue
        g0, g1 = sq / k, cross / k
        a = -cross / v_prev
        se_a = math.sqrt(k * (g0 * g0 + 3.0 * g1 * g1)) / v_prev
        if a - 1.0 > z * se_a:
            view[dims] = min(a, _MAX_SCALE)
        b = (sq - max(a, 0.0) * v_sum) / m_sum
        se_b = math.sqrt(2.0 * k * (g0 * g0 + 2.0 * g1 * g1) + (v_sum * se_a) ** 2) / m_sum
        if abs(b - 1.0) > z * se_b:
            motion[dims] = min(max(b, 1.0 / _MAX_SCALE), _MAX_SCALE)
    return view, motion


_MAX_SCALE = 100.0
"""The measured variances are kept within this factor of the declared ones."""


def noise_scales_json(scales: tuple[np.ndarray, np.ndarray]) -> dict[str, list[float]]:
    """The view's and the motion's scales (``noise_scales``) as the records write them."""
    view, motion = scales
    return {"view": [float(v) for v in view], "motion": [float(v) for v in motion]}


def _chi2_3(probability: float) -> float:
    """The chi-square quantile with 3 degrees of freedom (cached: one gate per run)."""
    value = _CHI2_3.get(probability)
    if value is None:
        from scipy.stats import chi2

        value = _CHI2_3[probability] = float(chi2.ppf(probability, 3))
    return value


_CHI2_3: dict[float, float] = {}
