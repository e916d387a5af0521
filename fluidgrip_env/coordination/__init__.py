"""The paper's low-level finger coordination: the Fig. 2 Petri net and the Table I modification."""

from fluidgrip_env.coordination.petri import GraspPetriNet
from fluidgrip_env.coordination.trajectory import TrajectoryModifier

__all__ = ["GraspPetriNet", "TrajectoryModifier"]
