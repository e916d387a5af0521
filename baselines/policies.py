"""The scripted policies' old import path; they live in `fluidgrip_env.policies`."""

from fluidgrip_env.policies.scripted import NoCoordination, PetriNetCoordination, PetriNetPhases

__all__ = ["NoCoordination", "PetriNetCoordination", "PetriNetPhases"]
