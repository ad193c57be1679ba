"""
The symbolic model: the only sub-package that imports SymPy and SymEngine.

``model`` derives A_i, 0T_N and dT (Eqs. 4-16); ``trig`` combines compound angles;
``motion`` gives the model in differential-motion form; ``tapes`` and ``build`` turn it
into the straight-line programs the numeric core runs; ``printers`` writes text, LaTeX,
JSON, C, Python and FORTRAN; ``storage`` keeps symbolic models in the cache.
"""
