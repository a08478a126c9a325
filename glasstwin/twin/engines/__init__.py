"""The engines that carry out a cell's macro actions: ``physics`` (contact physics) and ``timed``."""
