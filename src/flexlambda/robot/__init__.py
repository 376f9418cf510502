"""The lambda robot application, on the co-simulation core (``flexlambda.cosim``).

- ``model``: the flexible mechanism (strip FE, modal reduction), its compiled
  kinematics/dynamics kernel, the plant stepper, LuGre friction, the EE load
- ``control``: trajectory, feedforward (stable inversion), control laws, observers, gains
- ``fmus``: what builds the robot's FMUs from the adapters in the project's fmus/
- ``study``: scenarios, the monolithic reference, the paper's study, figures and tables
- ``sweep``: parameter studies of the robot system on Dask
- ``hil``: the robot as a real-time hardware stand-in
- ``parameters``: where the project's parameter sets (ssp/*.ssv) are found
"""
