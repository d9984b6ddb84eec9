import sys
from yade import *
from yade import utils
from yade.minieigenHP import Vector3
import yade.config

OUT = sys.argv[1]
# The high-precision builds represent Real as mpmath.mpf. Every number below is the decimal
# text of the double crossdem uses, read at the build's precision: a float128 run solves the
# same problem (the same inputs) with less round-off, which is what a reference is for.
HP = not isinstance(Vector3(1, 0, 0)[0], float)
if HP:
    import mpmath

    def real(x):
        return mpmath.mpf(x)

    def text(x):
        return mpmath.nstr(x, 25, min_fixed=-4, max_fixed=6)
else:
    def real(x):
        return float(x)

    def text(x):
        return '%.17g' % x
