"""The plant: hydraulics, finger mechanics, object contact and the sample integrator."""
