"""The former name of :mod:`pinvsc.viz.animate`, kept so that scripts written for it run.

``from pinvsc.animate import export_html`` gives the same function as
``pinvsc.export_html`` (this module is :mod:`pinvsc.viz.animate`).
"""

import sys

from pinvsc.viz import animate

sys.modules[__name__] = animate
