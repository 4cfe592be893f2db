"""The L1 controller's cost policies, by name: what each believes is :mod:`agvfleet.costs`.

Kept apart from the cost model so that the scenario check (:mod:`agvfleet.scenario`) names
them without importing the estimators.
"""

__all__ = ["POLICIES"]

#: ``euclidean`` (the floor's heuristic), ``static`` (the one-time characterisation),
#: ``estimated`` (learned on line per AGV and arc); the scenario's ``coordinator.policy``.
POLICIES = ("euclidean", "static", "estimated")
