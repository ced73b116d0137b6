"""Small shared pieces for the tests: an inline PD law that does not depend on `controllers`."""



def inline_pd(plant, obs, kp=900.0, kd=60.0):
    """τ = Aᵀ·diag(H)·a with a from eq. (2): the paper's outer loop, written independently."""
    a = (obs["theta_ddot_ref"] + kd * (obs["theta_dot_ref"] - obs["theta_dot"])
         + kp * (obs["theta_ref"] - obs["theta"]))
    return plant.action_from_axis_torque(plant.inertia_diag * a)
