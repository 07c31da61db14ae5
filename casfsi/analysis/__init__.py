"""Analyses of a built model that use the continuation machinery: the loaded static state and
the natural modes about it (:mod:`.modes`), the basis-convergence study of the frequencies
(:mod:`.convergence`), and the export of a model to AUTO-07p with its start orbit solved by
collocation (:mod:`.export`).

They sit above both :mod:`casfsi.model` (which builds the System and imports no solver) and
:mod:`casfsi.continuation` (whose load continuation finds the static state), so neither of
those imports the other.
"""
