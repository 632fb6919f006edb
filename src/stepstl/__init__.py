"""stepstl: language-conditioned robot planning with Signal Temporal Logic (STeP).

Importing the package loads nothing heavy: torch, mujoco and the LLM client are imported
only by the modules that need them.
"""

from stepstl.errors import StepError

__all__ = ["StepError", "__version__"]
__version__ = "0.1.0"
