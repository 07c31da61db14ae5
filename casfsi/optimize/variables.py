"""Design variables of a case: the declaration lives with the model
(:mod:`casfsi.model.variables`, which the System build reads); this module is the optimize
package's name for it."""
from ..model.variables import DesignVariable, as_design, design_variables, valid_names

__all__ = ["DesignVariable", "as_design", "design_variables", "valid_names"]
