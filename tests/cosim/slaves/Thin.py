"""A thin adapter: a class that defines no method of its own.

No function's __globals__ refers to this module's dict, so pythonfmu 0.7.0's
extra Py_DECREF of that dict in findClass frees it at the first instantiation.
"""
from thin_base import ThinBase


class Thin(ThinBase):
    pass
