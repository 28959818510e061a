"""The comparison of controllers, the gamma study and the tuning rule, built on ``simulate``."""
