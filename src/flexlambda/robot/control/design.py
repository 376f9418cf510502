"""The targets of the shipped gain design (control/gains.py turns them into ssp/gains.ssv).

A module of its own because the controllers need the design pose at run time
(the estimator is designed there too) while the design itself needs scipy and
the project's parameter files, which an FMU does not carry.
"""

DESIGN = {
    "pose": (-0.7, -0.4),  # the middle of the paper's path
    "ee_error": 3e-4,
    "ee_speed": 0.05,
    "elastic": 1e-3,
    "force": 30.0,
    "dob_stiffness": 5000.0,  # N/m added to the actuated joints by eq. (15)
    "fl_omega": 40.0,  # rad/s, computed torque of the rigid model
    "fl_zeta": 1.0,
    "observer_tau": 0.008,  # s, time constant of the momentum observer
    "load_tau": 0.015,  # s, low-pass of the estimate the desired configuration is re-solved for
    # On the sensors the law's gains blend into a softer design at rest at the path's end
    # (controller.ssv's x_ee_end, y_ee_end), where the shipped gains' cart loop meets the link's
    # third mode (docs/control.md §4, "Spillover").
    "rest_force": 15.0,  # N, the drive force weight of the rest design (the others as above)
    "rest_blend_from": 0.99,  # path position (0 start, 1 end) where the blend begins
    "rest_blend_to": 1.0,  # and where the rest gains hold alone (at rest)
}
