"""The ``plume`` mapper: source-term estimation with a shape-free correction of its misfit.

Modules: ``mapper`` (the method), ``options`` (its options and their ranges), ``state`` (its
state), ``model`` (the plume sum and its derivatives), ``fit`` (the Levenberg-Marquardt fit
of the parameters), ``geometry`` (the walls' images for a model, its field on the grid),
``search`` (adding and dropping sources), ``gate`` (which sources the map trusts),
``misfit`` (doubt where the model misfits its readings), ``unseen`` (σ for sources not yet
found). The reasons for each default: ``docs/plume.md``.
"""

from fieldseek.estimation.plume.mapper import PlumeMapper, PlumeMapState

__all__ = ["PlumeMapState", "PlumeMapper"]
