"""Figures of a run: KPIs from the event log (:mod:`.kpis`) and the cycle-time bound (:mod:`.bound`)."""
