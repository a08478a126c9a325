"""Dispatchers: the scripted ones (:mod:`.scripted`) and learned brains run through onnxruntime (:mod:`.brain`)."""

from glasstwin.policies.scripted import POLICY_NAMES, SCRIPTED, Policy, get_policy, make_random, scripted_for

__all__ = ["POLICY_NAMES", "SCRIPTED", "Policy", "get_policy", "make_random", "scripted_for"]
