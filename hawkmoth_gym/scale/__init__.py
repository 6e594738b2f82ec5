"""Parametric studies and training sweeps, in-process or on Ray.

:mod:`.grid` (``hawkmoth grid``) runs an analysis over a grid of model overrides;
:mod:`.cluster` connects to Ray (imported lazily: the core package never needs it). With
no address everything runs in this process and gives the same results.
"""
