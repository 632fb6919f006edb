"""The predicate library mu_j(z; theta) -> margin (positive = holds), for numpy and torch.

``import stepstl.predicates`` does not import torch; passing tensors does.
"""

from stepstl.predicates.library import (
    END_EFFECTOR, PARAM_KINDS, REGISTRY, ParamSpec, PredicateDef, PredicateInstance,
    describe_predicates, evaluate_channels, get_predicate, instance,
)

__all__ = [
    "END_EFFECTOR", "PARAM_KINDS", "REGISTRY", "ParamSpec", "PredicateDef", "PredicateInstance",
    "describe_predicates", "evaluate_channels", "get_predicate", "instance",
]
