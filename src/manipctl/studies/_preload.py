"""Imported by the process pool's forkserver: first tie its life to the study process's (the
kernel kills it when that process dies, and its workers with it), then load the compiled
kernels once, so that every worker forked from it starts warm.

Layer: ``manipctl.studies``; imports ``studies.worker``. Used by no module: the process pool's
forkserver imports it by name (``executor``).
"""

from ..processes import die_with_parent
from .worker import warm_up

die_with_parent()
warm_up()
