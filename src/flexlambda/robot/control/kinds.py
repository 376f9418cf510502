"""The controllers there are (control/controllers.py builds them).

A module of its own: a command checks a controller's name before anything is
loaded, without importing the control laws and their model.
"""
KINDS = ("ff", "fl", "nlc", "nlc-dob", "nlc-mdob", "nlc-kf", "lq-kf")
