"""The paper's studies: ``reproduce`` (its three scenarios and a claim-by-claim report), ``compare``
(every controller on every scenario, the paper's Section IV D) and ``tuning`` (the comparators'
one tuning rule). They import one way: ``claims`` (the names they share) <- ``tuning`` <-
``compare`` <- ``reproduce``.
"""
