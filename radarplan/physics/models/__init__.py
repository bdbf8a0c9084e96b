"""Physics models, each written once as CasADi expressions.

Every model works on CasADi SX/MX symbols (for the NLP) and on numpy arrays (for
evaluation and verification) through the same code path: the numeric helpers wrap
a CasADi Function and call it on column-stacked samples.
"""
