"""Independent references of the controllers' discretized problems (CasADi + IPOPT).

These are test and benchmark references, not the product's control path:
:mod:`visrhc.reference.rhc` (the receding horizon problem, eqs. 17–19, bounded or not) and
:mod:`visrhc.reference.vpc` (the visual predictive control problem).
"""
