"""The simulation: everything below the agent's references w_s (paper Fig. 4), one sample at a
time: the sample loop (`sample`: controller, plant, sensors, detection) and the gripper's
physics with its state (`physics.GraspSimulation`)."""
