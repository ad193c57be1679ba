# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
The symbolic model: the only sub-package that imports SymPy and SymEngine.

- ``model``: A_i, 0T_N and dT (Eqs. 4-16); ``trig`` combines compound angles;
- ``links``: the links as SymEngine expressions, under every symbolic form;
- ``motion``: the model in differential-motion form, what the compiled model is built from;
- ``tapes`` and ``build``: the straight-line programs the numeric core runs;
- ``options``: what ``scrpe derive`` can print and how;
- ``printers`` (text, LaTeX, JSON, FORTRAN), ``codegen`` (C, Python, FORTRAN subroutine)
  and ``expanded`` (the expanded and nested text without SymPy); ``render``, the one
  renderer of them all;
- ``cached_models``: symbolic models in the model cache.
"""
