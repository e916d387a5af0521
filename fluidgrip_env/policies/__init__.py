"""Every coordination policy in one home: the paper's Petri net and the uncoordinated plan as
policies with SB3's `predict` (`scripted`), and the action interfaces that put a learned agent
in the coordination's seat: one grasp phase per finger (`phase`) or a correction of the Petri
net's references (`residual`)."""

from fluidgrip_env.policies.phase import PhaseActionWrapper, make_modifier
from fluidgrip_env.policies.residual import DEFAULT_SCALE, ResidualActionWrapper
from fluidgrip_env.policies.scripted import NoCoordination, PetriNetCoordination, PetriNetPhases

__all__ = ["DEFAULT_SCALE", "NoCoordination", "PetriNetCoordination", "PetriNetPhases",
           "PhaseActionWrapper", "ResidualActionWrapper", "make_modifier"]
