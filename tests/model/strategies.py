"""Hypothesis strategies shared by the model's property tests."""

from __future__ import annotations

from hypothesis import strategies as st

from backend.model.params import StickSlipParams

#: Paper-model parameters over a wide box: J [kg·m²], k_r [N·m/rad], T_smax [N·m], and
#: T_k = ratio · T_smax [N·m] (ratio < 1, so T_k < T_smax).
params_strategy = st.builds(
    lambda inertia, k_r, t_smax, ratio: StickSlipParams(inertia, k_r, ratio * t_smax, t_smax),
    st.floats(1e-4, 0.1),
    st.floats(5.0, 500.0),
    st.floats(0.05, 2.0),
    st.floats(0.0, 0.95),
)
