# C types for the host's compiled build of confidence.py (hatch_build.py, Cython's
# "augmenting .pxd"). The camera never sees this file: it runs the .py text as it is.
# Only loop variables are typed (doubles and indices; `means` rows stay untyped: lists on
# the pure path, tuples from the compiled cell means); the arithmetic is the .py's own,
# compiled without FMA contraction, so results equal CPython's bit for bit (tested).
import cython

@cython.locals(threshold=cython.double, decay=cython.double, ma=cython.double, mb=cython.double,
               p00=cython.double, p01=cython.double, p10=cython.double, p11=cython.double,
               cols=cython.Py_ssize_t, r=cython.Py_ssize_t, c=cython.Py_ssize_t,
               a=cython.double, b=cython.double, da=cython.double, db=cython.double,
               m=cython.double, k=cython.double, v=cython.double,
               twice=cython.bint, row=list, filled=list)
cpdef list update_confidence(conf, means, params)

@cython.locals(limit_m=cython.double, decay=cython.double, bg_weight=cython.double,
               cols=cython.Py_ssize_t, r=cython.Py_ssize_t, c=cython.Py_ssize_t,
               a=cython.double, b=cython.double, m=cython.double, da=cython.double,
               db=cython.double, u=cython.double, v=cython.double, d=cython.double,
               bound=cython.double, k=cython.double, v=cython.double, ok=cython.bint,
               twice=cython.bint, row=list, filled=list)
cpdef list update_confidence_models(conf, means, params)

@cython.locals(ch=cython.Py_ssize_t, cw=cython.Py_ssize_t, total=cython.double,
               count=cython.Py_ssize_t, r=cython.Py_ssize_t, c=cython.Py_ssize_t, row=list)
cpdef double blob_confidence(conf, Py_ssize_t x, Py_ssize_t y, Py_ssize_t w, Py_ssize_t h, params)
