"""Display units at the edges: each constant is the SI value of one display
unit (``x_si = x_display * UNIT``, ``x_display = x_si / UNIT``)."""
import math

DEG = math.pi / 180.0               # rad per degree
ARCMIN = DEG / 60.0                 # rad per arcminute
ARCSEC = ARCMIN / 60.0              # rad per arcsecond
RPM = 2.0 * math.pi / 60.0          # rad/s per revolution per minute
G = 1e-3                            # kg per gram
KGMM2 = 1e-6                        # kg m^2 per kg mm^2
