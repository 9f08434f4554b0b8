"""Element types: one module per type, each owning its terms (see :mod:`.base`).

The list of types is :mod:`.registry`; the compiled assembly that loops over them is
generated from it (:mod:`mbsim.kernels.generate` writes :mod:`mbsim.kernels._assembled`).
"""
