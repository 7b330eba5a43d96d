"""The mutations of ``make mutate``, one module per area; ``MUTATIONS`` holds them all."""

from tests.mutations import codegen, control, model, runtime
from tests.mutations.base import Mutation

MUTATIONS = (*model.MUTATIONS, *control.MUTATIONS, *codegen.MUTATIONS, *runtime.MUTATIONS)

__all__ = ["MUTATIONS", "Mutation"]
