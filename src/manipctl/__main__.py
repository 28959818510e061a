"""``python -m manipctl``: the command line (``manipctl.cli.main``).

Layer: the very top, above ``manipctl.cli``: the one module that imports the command line;
nothing imports it.
"""

from .cli import main

main()
