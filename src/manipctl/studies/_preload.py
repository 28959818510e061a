"""Imported by the process pool's forkserver: load the compiled kernels once there."""

from .worker import warm_up

warm_up()
