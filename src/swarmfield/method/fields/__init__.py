"""Potential fields: pure functions of positions, targets and obstacle contacts.

``apf`` holds the classical field (eqs. 4-10), ``aapf`` the adaptive field (eqs. 11-18) and
``separation`` the UAV-UAV repulsion (not in the paper). Every force has its potential beside
it, so ``F = -grad U`` can be checked and the escape (eq. 20) can use the energy.
"""

from swarmfield.method.fields import aapf, apf, separation

__all__ = ["aapf", "apf", "separation"]
