"""A controller trained by gradient through a differentiable copy of the arm.

Needs torch (the ``sb3`` extra); ``import handreach`` never imports this package.
``arm``: the torch copy of one physical step and of the sensor; ``controller``: the
MLP policy, its backprop-through-time training and its folder (read back by
``handreach.reachers.load_any`` as a baseline with algo 'gradient').
"""
