"""The Gaussian-process surrogate of the rating surface (scikit-learn's GaussianProcessRegressor).

rating = m + f(u) + b_p + ε, with
- m the mean of the ratings so far (the prior mean);
- f ~ GP(0, s²·Matérn-5/2(‖u − u'‖/ℓ)) over the normalized box u ∈ [0, 1]^d, or with
  ``additive_share`` a > 0, f ~ GP(0, s²·[a·(1/d)·Σ_i Matérn-5/2(|u_i − u'_i|/ℓ) + (1 − a)·
  Matérn-5/2(‖u − u'‖/ℓ)]): main effects plus interactions (the paper analysed main effects;
  docs/adaptive.md, "Surrogate");
- b_p ~ N(0, τ²) a per-participant offset (group mode; one participant gives a constant shift);
- ε ~ N(0, σ²) the trial noise.

The hyperparameters s, ℓ, σ and τ are set, not fitted: with 20 noisy ratings a maximum-likelihood
fit of four hyperparameters is unstable (measured: it lost to the 54-trial grid, while the set
values below beat it). The values come from the paper (docs/adaptive.md): σ = 0.3 from its SD 0.33;
s = 0.6 from the spread of its cell means (main effects up to ±0.28 per factor, three factors);
ℓ = 0.5 because its levels, each a just-perceivable step from the reference, lie 0.2–0.4 apart
in normalized units and the ratings change smoothly over two or three such steps.

:func:`average` forms the Bayesian model average of several such GPs fitted to the same ratings
(weights ∝ prior × marginal likelihood), :class:`Averaged`, with the same ``predict`` and
``sample`` as one :class:`Surrogate`. :func:`fit_censored` fits with the ratings at the scale's
ends as censored (``censored_ends``): imputed (:func:`censored_ratings`) or by expectation
propagation (:func:`censored_fit`).
"""

from __future__ import annotations

import warnings
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from scipy.linalg import solve_triangular
from scipy.stats import norm, truncnorm
from sklearn.exceptions import ConvergenceWarning
from sklearn.gaussian_process import GaussianProcessRegressor
from sklearn.gaussian_process.kernels import Hyperparameter, Kernel, Matern

FloatArray = npt.NDArray[np.float64]


class GroupKernel(Kernel):  # type: ignore[misc]
    """s_f²·Matérn-5/2(u) + (s_a²/d)·Σ_i Matérn-5/2(u_i) on the first ``dimension`` columns,
    plus τ²·[same participant].

    The first term is the full surface (every interaction), the second its additive part, one
    1-D Matérn per axis (``additive_variance`` s_a² is the variance of their sum; 0, the
    default, leaves the full kernel alone, exactly as before the additive part existed). The
    last input column is the participant's index (a float); a negative index is a participant
    never seen, so it shares no offset with anyone. Hyperparameters are fixed.
    """

    def __init__(
        self,
        dimension: int = 1,
        signal_variance: float = 0.36,
        length_scale: float = 0.5,
        participant_variance: float = 0.0,
        additive_variance: float = 0.0,
    ) -> None:
        self.dimension = dimension
        self.signal_variance = signal_variance
        self.length_scale = length_scale
        self.participant_variance = participant_variance
        self.additive_variance = additive_variance

    @property
    def hyperparameter_length_scale(self) -> Hyperparameter:
        return Hyperparameter("length_scale", "numeric", "fixed")

    def _matern(self) -> Matern:
        return Matern(length_scale=self.length_scale, length_scale_bounds="fixed", nu=2.5)

    def additive(self, X: FloatArray, Y: FloatArray) -> FloatArray:
        """(s_a²/d)·Σ_i Matérn-5/2(X_i, Y_i): the additive part alone, (len(X), len(Y))."""
        d = self.dimension
        matern = self._matern()
        total = np.zeros((X.shape[0], Y.shape[0]))
        for i in range(d):
            total += matern(X[:, i : i + 1], Y[:, i : i + 1])
        return np.asarray(self.additive_variance / d * total, dtype=np.float64)

    def __call__(
        self, X: FloatArray, Y: FloatArray | None = None, eval_gradient: bool = False
    ) -> FloatArray | tuple[FloatArray, FloatArray]:
        d = self.dimension
        other = X if Y is None else Y
        spatial = self.signal_variance * self._matern()(X[:, :d], other[:, :d])
        if self.additive_variance > 0:
            spatial = spatial + self.additive(X, other)
        same = (X[:, d][:, None] == other[:, d][None, :]) & (X[:, d][:, None] >= 0)
        k = spatial + self.participant_variance * same
        if eval_gradient:
            return k, np.empty((X.shape[0], X.shape[0], 0))
        return np.asarray(k, dtype=np.float64)

    def diag(self, X: FloatArray) -> FloatArray:
        known = X[:, self.dimension] >= 0
        return np.asarray(
            self.signal_variance + self.additive_variance + self.participant_variance * known,
            dtype=np.float64,
        )

    def is_stationary(self) -> bool:
        return False


@dataclass(frozen=True, slots=True)
class Surrogate:
    """A fitted surrogate; ``predict`` gives the posterior of rating − noise at stimuli."""

    model: GaussianProcessRegressor
    prior_mean: float
    dimension: int
    participant_variance: float

    def predict(self, u: FloatArray, participant: int = -1) -> tuple[FloatArray, FloatArray]:
        """Posterior mean and SD [rating points] of f + b_p at normalized ``u`` (n × d).

        ``participant = -1`` gives the group surface f alone (the offset's prior removed).
        """
        column = np.full((u.shape[0], 1), float(participant))
        mean, sd = self.model.predict(np.hstack([u, column]), return_std=True)
        # An index never seen (−1) shares no offset with any rating, so this is f's posterior.
        return np.asarray(mean, dtype=np.float64) + self.prior_mean, np.asarray(sd, np.float64)

    def cross_covariance(self, u: FloatArray, v: FloatArray, participant: int = -1) -> FloatArray:
        """Posterior covariance of f + b_p between points ``u`` (n × d) and ``v`` (m × d):
        k(u, v) − k(u, X) (K + σ²I)⁻¹ k(X, v), from the fitted Cholesky factor; (n, m)."""
        gp = self.model
        a = np.hstack([u, np.full((u.shape[0], 1), float(participant))])
        b = np.hstack([v, np.full((v.shape[0], 1), float(participant))])
        kernel = gp.kernel_
        left = solve_triangular(gp.L_, kernel(gp.X_train_, a), lower=True)
        right = solve_triangular(gp.L_, kernel(gp.X_train_, b), lower=True)
        return np.asarray(kernel(a, b) - left.T @ right, dtype=np.float64)

    @property
    def log_evidence(self) -> float:
        """The log marginal likelihood of the ratings under this prior (nats)."""
        return float(self.model.log_marginal_likelihood_value_)

    def sample(
        self, u: FloatArray, draws: int, seed: int | list[int], participant: int = -1
    ) -> FloatArray:
        """Joint posterior draws of f + b_p at ``u``: an array (len(u), draws).

        Drawn as mean + L·z, L the Cholesky factor of the posterior covariance (with a 1e-9
        jitter; an eigen-decomposition if near-duplicate points still defeat it), z from
        ``numpy.random.default_rng(seed)``.
        """
        column = np.full((u.shape[0], 1), float(participant))
        mean, cov = self.model.predict(np.hstack([u, column]), return_cov=True)
        cov = np.asarray(cov, dtype=np.float64) + 1e-9 * np.eye(u.shape[0])
        try:
            factor = np.linalg.cholesky(cov)
        except np.linalg.LinAlgError:  # near-duplicate points: a symmetric square root instead
            values, vectors = np.linalg.eigh(cov)
            factor = vectors * np.sqrt(np.clip(values, 0.0, None))
        z = np.random.default_rng(seed).standard_normal((u.shape[0], draws))
        return np.asarray(mean, dtype=np.float64)[:, None] + factor @ z + self.prior_mean


def fit(
    u: FloatArray,
    ratings: FloatArray,
    participants: npt.NDArray[np.int64],
    *,
    signal_sd: float,
    length_scale: float,
    noise_sd: float,
    participant_sd: float,
    additive_share: float = 0.0,
    sites: tuple[FloatArray, float] | None = None,
) -> Surrogate:
    """Condition the GP on normalized stimuli ``u`` (n × d), their ratings and participants.

    ``additive_share`` a splits the prior variance s² of f: a·s² to its additive part (one 1-D
    Matérn per axis), (1 − a)·s² to the full Matérn (the interactions); 0 is the full kernel.
    ``sites`` (EP of censored ratings, :func:`censored_fit`): each rating's own noise variance
    and the prior mean m, instead of σ² for all and the ratings' mean.
    """
    dimension = u.shape[1]
    grouped = len(set(participants.tolist())) > 1
    tau2 = participant_sd**2 if grouped else 0.0
    variance = signal_sd**2
    kernel = GroupKernel(
        dimension,
        variance * (1.0 - additive_share),
        length_scale,
        tau2,
        variance * additive_share,
    )
    alpha, prior_mean = sites if sites is not None else (noise_sd**2, float(np.mean(ratings)))
    model = GaussianProcessRegressor(kernel, alpha=alpha, optimizer=None)
    X = np.hstack([u, participants.astype(np.float64)[:, None]])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ConvergenceWarning)
        model.fit(X, ratings - prior_mean)
    return Surrogate(model, prior_mean, dimension, tau2)


@dataclass(frozen=True, slots=True)
class Averaged:
    """A Bayesian model average of fitted surrogates (the same data, other priors).

    Member m has posterior weight w_m ∝ prior_m · p(ratings | member m), its marginal likelihood
    (the GP's evidence, all hyperparameters fixed). The posterior of f is the mixture
    Σ w_m · GP_m: its mean is Σ w_m μ_m, its variance Σ w_m (σ_m² + μ_m²) − mean², and a joint
    draw is a draw of one member (chosen with probability w_m) from that member's posterior.
    """

    members: tuple[Surrogate, ...]
    weights: tuple[float, ...]

    def predict(self, u: FloatArray, participant: int = -1) -> tuple[FloatArray, FloatArray]:
        """The mixture's posterior mean and SD [rating points] at normalized ``u`` (n × d)."""
        mean = np.zeros(u.shape[0])
        second = np.zeros(u.shape[0])
        for member, weight in zip(self.members, self.weights, strict=True):
            m, sd = member.predict(u, participant)
            mean += weight * m
            second += weight * (sd**2 + m**2)
        return mean, np.sqrt(np.clip(second - mean**2, 0.0, None))

    def sample(
        self, u: FloatArray, draws: int, seed: int, participant: int = -1
    ) -> FloatArray:
        """Joint posterior draws of the mixture at ``u``: (len(u), draws), seeded.

        The number of draws from each member is multinomial(draws, w) from
        ``default_rng(seed)``; member m's draws are seeded ``[seed, m]``.
        """
        counts = np.random.default_rng(seed).multinomial(draws, np.asarray(self.weights))
        parts = [
            member.sample(u, int(count), seed=[seed, m], participant=participant)
            for m, (member, count) in enumerate(zip(self.members, counts, strict=True))
            if count > 0
        ]
        return np.hstack(parts)


def average(members: tuple[Surrogate, ...], prior: tuple[float, ...]) -> Averaged:
    """The model average of ``members`` (fitted to the same ratings) with prior weights
    ``prior`` (positive; normalised here): w_m ∝ prior_m · exp(log evidence_m)."""
    log_w = np.log(np.asarray(prior, dtype=np.float64)) + np.array(
        [m.log_evidence for m in members]
    )
    w = np.exp(log_w - log_w.max())
    return Averaged(members, tuple(float(v) for v in w / w.sum()))


#: Rounds of imputation (or EP) of the censored ratings (fixed, so a fit is deterministic).
CENSORED_ROUNDS = 3
#: EP sites of :func:`fit`: every rating's noise variance and the prior mean (None: σ², mean).
Sites = tuple[FloatArray, float] | None


def _training_posterior(
    model: Surrogate | Averaged, u: FloatArray, participants: npt.NDArray[np.int64]
) -> tuple[FloatArray, FloatArray]:
    """Posterior mean and SD of f + b_p at the training points, each with its own participant."""
    mean = np.empty(u.shape[0])
    sd = np.empty(u.shape[0])
    for p in sorted(set(participants.tolist())):
        rows = participants == p
        mean[rows], sd[rows] = model.predict(u[rows], int(p))
    return mean, sd


def _censored(
    ratings: FloatArray, ends: tuple[float, float, float]
) -> tuple[npt.NDArray[np.bool_], npt.NDArray[np.bool_]]:
    """Which ratings are at the scale's top, and which at either end (``ends`` as in
    :func:`censored_ratings`)."""
    low, high, _ = ends
    top = ratings >= high - 1e-9
    return top, top | (ratings <= low + 1e-9)


def _cavity(
    mean: FloatArray, sd: FloatArray, site_var: FloatArray | float, site_y: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """Mean and variance of f at a rating with the rating's own Gaussian site (its value
    ``site_y``, its noise variance ``site_var``) taken out of the fitted posterior N(mean, sd²):
    the leave-one-out (cavity) distribution."""
    posterior_var = np.maximum(sd**2, 1e-12)
    var = 1.0 / np.maximum(1.0 / posterior_var - 1.0 / site_var, 1e-9)
    return var * (mean / posterior_var - site_y / site_var), var


def censored_ratings(
    fit_model: Callable[[FloatArray], Surrogate | Averaged],
    u: FloatArray,
    ratings: FloatArray,
    participants: npt.NDArray[np.int64],
    ends: tuple[float, float, float],
    noise_sd: float,
) -> FloatArray:
    """The ratings with those at the scale's ends replaced by an expectation of their latent
    value (rating points), as censored observations.

    ``ends`` is (low, high, half_step): the scale's minimum, maximum and half its step. A
    rating at ``high`` is taken as "the latent rating yᵢ ≥ high − half_step" (one at
    ``low``: "yᵢ ≤ low + half_step"; ``half_step`` is half the scale's step). Each of
    ``CENSORED_ROUNDS`` rounds fits ``fit_model`` to the current ratings, forms each censored
    rating's leave-one-out predictive distribution N(μ₋ᵢ, s₋ᵢ² + σ²) from the fitted
    posterior N(μᵢ, sᵢ²) of f there (1/s₋ᵢ² = 1/sᵢ² − 1/σ², μ₋ᵢ = s₋ᵢ²·(μᵢ/sᵢ² − yᵢ/σ²);
    exact for one GP, a moment approximation for a model average) and replaces yᵢ by that
    distribution's mean truncated to [high − half_step, ∞) (or (−∞, low + half_step]): an
    EM-style imputation, deterministic.
    """
    low, high, half_step = ends
    top, censored = _censored(ratings, ends)
    if not np.any(censored):
        return ratings
    y = ratings.astype(np.float64).copy()
    var_noise = noise_sd**2
    for _ in range(CENSORED_ROUNDS):
        mean, sd = _training_posterior(fit_model(y), u[censored], participants[censored])
        loo_mean, loo_var = _cavity(mean, sd, var_noise, y[censored])
        scale = np.sqrt(loo_var + var_noise)
        lower = np.where(top[censored], (high - half_step - loo_mean) / scale, -np.inf)
        upper = np.where(top[censored], np.inf, (low + half_step - loo_mean) / scale)
        y[censored] = truncnorm.mean(lower, upper, loc=loo_mean, scale=scale)
    return y


def _tilted(
    mean: FloatArray, var: FloatArray, bound: FloatArray, sign: FloatArray, noise_sd: float
) -> tuple[FloatArray, FloatArray]:
    """Mean and variance of N(f; mean, var)·Φ(sign·(f − bound)/σ) (normalised): f's cavity
    times the censored likelihood P(y ≥ bound | f) (sign +1) or P(y ≤ bound | f) (sign −1)."""
    total = np.sqrt(var + noise_sd**2)
    z = sign * (mean - bound) / total
    ratio = np.exp(norm.logpdf(z) - norm.logcdf(z))
    return mean + sign * var * ratio / total, var - var**2 * ratio * (z + ratio) / total**2


def censored_fit(
    fit_model: Callable[[FloatArray, Sites], Surrogate | Averaged],
    u: FloatArray,
    ratings: FloatArray,
    participants: npt.NDArray[np.int64],
    ends: tuple[float, float, float],
    noise_sd: float,
) -> Surrogate | Averaged:
    """The surrogate with the ratings at the scale's ends as censored, by expectation
    propagation (``ends`` as in :func:`censored_ratings`).

    A censored rating's likelihood, P(y ≥ high − half_step | f) = Φ((f − high + half_step)/σ)
    (at the bottom P(y ≤ low + half_step | f)), is replaced by a Gaussian site, a pseudo-rating
    with its own noise variance, fitted by ``CENSORED_ROUNDS`` parallel EP rounds (from the
    rating itself with σ²): cavity from the fitted posterior, moments of the tilted
    distribution, new site. A weak site (the latent value far inside its censored range) has a
    large variance, so it pulls the surface less than an exact rating would. The prior mean m
    is the ratings' mean, as without censoring. For a model average the fitted posterior is
    the mixture's moments (an approximation), and its weights read the sites' evidence.
    """
    low, high, half_step = ends
    top, censored = _censored(ratings, ends)
    if not np.any(censored):
        return fit_model(ratings, None)
    prior_mean = float(np.mean(ratings))
    y = ratings.astype(np.float64).copy()
    alpha = np.full(len(y), noise_sd**2)
    bound = np.where(top, high - half_step, low + half_step)[censored]
    sign = np.where(top, 1.0, -1.0)[censored]
    for _ in range(CENSORED_ROUNDS):
        mean, sd = _training_posterior(
            fit_model(y, (alpha, prior_mean)), u[censored], participants[censored]
        )
        cavity_mean, cavity_var = _cavity(mean, sd, alpha[censored], y[censored])
        t_mean, t_var = _tilted(cavity_mean, cavity_var, bound, sign, noise_sd)
        precision = np.clip(1.0 / t_var - 1.0 / cavity_var, 1e-4, 1e4)
        shift = t_mean / t_var - cavity_mean / cavity_var
        alpha[censored], y[censored] = 1.0 / precision, shift / precision
    return fit_model(y, (alpha, prior_mean))


def fit_censored(
    fit_model: Callable[[FloatArray, Sites], Surrogate | Averaged],
    u: FloatArray,
    ratings: FloatArray,
    participants: npt.NDArray[np.int64],
    ends: tuple[float, float, float],
    noise_sd: float,
    method: str,
) -> Surrogate | Averaged:
    """The surrogate with the ratings at the scale's ends as censored: ``method`` ``ep``
    (:func:`censored_fit`) or ``impute`` (:func:`censored_ratings`, then one fit)."""
    if method == "ep":
        return censored_fit(fit_model, u, ratings, participants, ends, noise_sd)
    imputed = censored_ratings(
        lambda y: fit_model(y, None), u, ratings, participants, ends, noise_sd
    )
    return fit_model(imputed, None)
