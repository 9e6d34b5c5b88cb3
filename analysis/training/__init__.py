"""Training mode statistics on the answers CSV (one row per answer; docs/analysis.md "Training").

Modules, one concept each: ``answers`` (reading and validating the CSV), ``accuracy`` (Wilson
intervals), ``confusion``, ``kappa`` (weighted kappa against the truth), ``consistency``
(Fleiss' kappa and ICC(2,1) across grading clinicians), ``learning`` (curves and the logistic
mixed model), ``pipeline`` (everything together and the ``training`` summary), ``figures``,
``report`` and ``synthetic`` (generated answers with known accuracy).
"""
