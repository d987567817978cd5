"""SymPy layer: symbolic equations, derived once per process and cached.

Only :mod:`hexlin.linear`, :mod:`hexlin.timedomain` and the closed-form reports use it;
front ends never reach in here.
"""
