"""Reports: claims of the letter checked against measured metrics, as Markdown and HTML.

``claims``   the letter's claims as small named checks (metric + rule -> verdict)
``document`` a minimal block model rendered to Markdown and to self-contained HTML
``plots``    the gamma-study figures (ratio and peak torque against gamma)
``build``    assembles the report of one or several comparison studies
"""
