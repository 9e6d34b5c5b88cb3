"""Hypothesis strategies shared by the model's property tests."""

from __future__ import annotations

from hypothesis import strategies as st

from backend.model.params import StickSlipParams


def paper_params(min_ratio: float = 0.0) -> st.SearchStrategy[StickSlipParams]:
    """Paper-model parameters over a wide box: J [kg·m²], k_r [N·m/rad], T_smax [N·m], and
    T_k = ratio · T_smax [N·m], ratio from ``min_ratio`` to 0.95 (< 1, so T_k < T_smax)."""
    return st.builds(
        lambda inertia, k_r, t_smax, ratio: StickSlipParams(inertia, k_r, ratio * t_smax, t_smax),
        st.floats(1e-4, 0.1),
        st.floats(5.0, 500.0),
        st.floats(0.05, 2.0),
        st.floats(min_ratio, 0.95),
    )


params_strategy = paper_params()
