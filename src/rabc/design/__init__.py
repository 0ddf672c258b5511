"""Controller synthesis: RABC and its ABC / RABC1 variants, and the gain condition (53)."""

from .gains import GainCondition, gain_condition
from .rabc import ABC, RABC, RABC1, GainConditionWarning

__all__ = ["RABC", "ABC", "RABC1", "GainCondition", "gain_condition", "GainConditionWarning"]
