"""The job schema, one module per YAML section, and errors that name the field.

``JobConfig`` (:mod:`.job`) holds the sections: ``env`` (:mod:`.env`), ``contexts``
(:mod:`.contexts`), ``training`` (:mod:`.training`), ``clustering`` and ``tree``
(:mod:`.tree`), ``experiment`` (:mod:`.experiment`); every section derives from one strict
base (:mod:`.base`). Cross-section checks are in :mod:`.checks`.
"""

from ctxtree.config.base import ConfigError, StrictSection, first_error, reject_non_finite
from ctxtree.config.contexts import ContextsConfig, FeatureSpec, GroupSpec, RangeSpec, TransformSpec
from ctxtree.config.env import EnvConfig
from ctxtree.config.job import JobConfig

__all__ = [
    "ConfigError",
    "ContextsConfig",
    "EnvConfig",
    "FeatureSpec",
    "GroupSpec",
    "JobConfig",
    "RangeSpec",
    "StrictSection",
    "TransformSpec",
    "first_error",
    "reject_non_finite",
]
