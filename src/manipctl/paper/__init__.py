"""The letter's layer: its comparison of controllers, the tuning rule, the claims of its
Section IV checked one by one, and the report. Built on the generic core (``simulate``,
metrics, studies), which never imports this package; only the command line (``manipctl.cli``)
imports it.

Its modules, top to bottom (each imports only those below it; pyproject.toml's
import-linter contract "The paper layer's own order" checks it):

report         assembles the report of one or several comparison studies
report_tables  the report's tables of one study
tuning         fair gains for the comparison laws: a stated rule applied to a stated grid
claims         the letter's claims (their text) bound to their checks
compare        every controller on the identical scenario; the gamma study of Figs. 9-10;
               metrics.json and the figures of a study (``write_study``)
checks         the rule of each claim: Evidence -> Verdict
robustness     the robustness columns, run as studies
bandwidth      the local bandwidth of a law along a run
plots          the Pareto and gamma-study figures
verdicts       Evidence, Verdict and the helpers the checks and the report share
ranking        a run's outcome in words, and the Pareto ranking over the objectives
document       a minimal block model rendered to Markdown and to self-contained HTML
"""
