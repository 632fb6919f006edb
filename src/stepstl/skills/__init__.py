"""The skill catalog: typed parameters, supported constraints, default executors, STL templates."""

from stepstl.skills.catalog import (
    ALL_CONSTRAINTS, CONSTRAINT_KINDS, DEFAULT_CATALOG, DEFAULT_SKILLS, PARAM_TYPES, Atom, Catalog,
    ConstraintKind, SkillDef, SkillGoal, SkillParam, Target, default_catalog,
)
from stepstl.skills.units import quantity, vector

__all__ = [
    "ALL_CONSTRAINTS", "CONSTRAINT_KINDS", "DEFAULT_CATALOG", "DEFAULT_SKILLS", "PARAM_TYPES",
    "Atom", "Catalog", "ConstraintKind", "SkillDef", "SkillGoal", "SkillParam", "Target",
    "default_catalog", "quantity", "vector",
]
