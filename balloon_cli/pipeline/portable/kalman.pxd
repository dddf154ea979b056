# C types for the host's compiled build of kalman.py (see confidence.pxd). The camera
# never sees this file. predict and correct are written out entry by entry; typing
# their scalars as doubles compiles every product and sum to one C double operation
# (no FMA contraction), equal to CPython's bit for bit (tests/pipeline/
# test_kalman_closed_form.py). Left as Python objects on purpose: state, params, the
# rows, `tracking` (stored as given) and max_cov_trace (compared as Python compares).
# Every sum is on doubles: Cython 3.3's generic `object + object` returns the float
# operand unchanged when the other is the int 0, so `-0.0 + 0` would stay -0.0
# (CPython: 0.0).
import cython

@cython.locals(legacy=cython.bint, dt=cython.double, q=cython.double,
               vel_decay=cython.double, alpha=cython.double, px=cython.double,
               py=cython.double, sx=cython.double, sy=cython.double,
               x0=cython.double, x1=cython.double, x2=cython.double, x3=cython.double,
               p00=cython.double, p01=cython.double, p02=cython.double, p03=cython.double,
               p10=cython.double, p11=cython.double, p12=cython.double, p13=cython.double,
               p20=cython.double, p21=cython.double, p22=cython.double, p23=cython.double,
               p30=cython.double, p31=cython.double, p32=cython.double, p33=cython.double,
               a00=cython.double, a01=cython.double, a02=cython.double, a03=cython.double,
               a10=cython.double, a11=cython.double, a12=cython.double, a13=cython.double,
               a20=cython.double, a21=cython.double, a22=cython.double, a23=cython.double,
               a30=cython.double, a31=cython.double, a32=cython.double, a33=cython.double,
               t00=cython.double, t11=cython.double, x=list, p=list)
cpdef predict(state, params)

@cython.locals(legacy=cython.bint, r=cython.double, dt=cython.double, alpha=cython.double,
               x0=cython.double, x1=cython.double, x2=cython.double, x3=cython.double,
               p00=cython.double, p01=cython.double, p02=cython.double, p03=cython.double,
               p10=cython.double, p11=cython.double, p12=cython.double, p13=cython.double,
               p20=cython.double, p21=cython.double, p22=cython.double, p23=cython.double,
               p30=cython.double, p31=cython.double, p32=cython.double, p33=cython.double,
               h00=cython.double, h01=cython.double, h10=cython.double, h11=cython.double,
               h20=cython.double, h21=cython.double, h30=cython.double, h31=cython.double,
               s00=cython.double, s11=cython.double, det=cython.double,
               i00=cython.double, i01=cython.double, i10=cython.double, i11=cython.double,
               k00=cython.double, k01=cython.double, k10=cython.double, k11=cython.double,
               k20=cython.double, k21=cython.double, k30=cython.double, k31=cython.double,
               zx=cython.double, zy=cython.double, y0=cython.double, y1=cython.double,
               u0=cython.double, u1=cython.double, u2=cython.double, u3=cython.double,
               m00=cython.double, m01=cython.double, m10=cython.double, m11=cython.double,
               m20=cython.double, m21=cython.double, m30=cython.double, m31=cython.double,
               n00=cython.double, n01=cython.double, n02=cython.double, n03=cython.double,
               n10=cython.double, n11=cython.double, n12=cython.double, n13=cython.double,
               n20=cython.double, n21=cython.double, n22=cython.double, n23=cython.double,
               n30=cython.double, n31=cython.double, n32=cython.double, n33=cython.double,
               vx_obs=cython.double, vy_obs=cython.double, x=list, p=list)
cpdef correct(state, z, params)
