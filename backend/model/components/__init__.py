"""The symptom library: pure rendering components, composed by :mod:`backend.model.render`.

Each module holds one kind: its parameter dataclass, state, ``step`` and TOML form, with its
equation and literature in the docstring and in docs/model.md.

* :mod:`~backend.model.components.crepitus`: the paper's model in a window and a direction.
* :mod:`~backend.model.components.roughness`: crepitus with T_smax modulated over angle.
* :mod:`~backend.model.components.slip_transient`: a decaying vibration at each slip onset.
* :mod:`~backend.model.components.spasticity`: λ-model catch, passive tone, clasp-knife.
* :mod:`~backend.model.components.rigidity`: lead-pipe, optionally cogwheel.
* :mod:`~backend.model.components.contracture`: a limit angle with a soft, firm or hard end-feel.
"""

from types import MappingProxyType
from typing import Final

from backend.model.components import (
    contracture,
    crepitus,
    rigidity,
    roughness,
    slip_transient,
    spasticity,
)
from backend.model.components.base import (
    RE35_LIMITS,
    ComponentError,
    ComponentKind,
    DeviceLimits,
)

#: kind → its functions, in the order docs/model.md describes them.
KINDS: Final = MappingProxyType(
    {
        spec.kind: spec
        for spec in (
            crepitus.KIND_SPEC,
            roughness.KIND_SPEC,
            slip_transient.KIND_SPEC,
            spasticity.KIND_SPEC,
            rigidity.KIND_SPEC,
            contracture.KIND_SPEC,
        )
    }
)

__all__ = ["KINDS", "RE35_LIMITS", "ComponentError", "ComponentKind", "DeviceLimits"]
